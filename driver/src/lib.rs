//! PI speed-tracking driver with cycle feed-forward.
