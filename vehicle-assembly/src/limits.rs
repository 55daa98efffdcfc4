//! The bounds that keep every job finite: the step size, the number of steps, connection
//! delays (the size of the files read is bounded by `plant_data::files`). Each is documented in
//! `docs/LIMITS.md`; a job beyond one is refused before it starts, naming the count and its
//! cause.

use plant_core::text::num;

use crate::AssemblyError;

/// Smallest and largest `time_step_s`, s. The shipped models are written for 0.01 s (the
/// closed-loop vehicles, the component benches) and 0.1 s (the i3 e-drive bench on a 10 Hz
/// log); below 0.1 ms a run is dominated by rounding of the time, above 1 s the explicit
/// integrators of the drivetrain and the controllers' discrete logic no longer hold.
pub const TIME_STEP_RANGE_S: (f64, f64) = (1e-4, 1.0);

/// Largest number of steps a job runs unless allowed more (`--max-steps N`): 20 million
/// steps is 55 h of driving at 0.01 s, about 20 s of one core for the closed-loop vehicle.
pub const MAX_STEPS: u64 = 20_000_000;

/// Largest delay of a connection, in steps: a delay line holds this many values (8 MB).
pub const MAX_DELAY_STEPS: u32 = 1_000_000;

/// Checks a topology's step.
pub fn check_time_step(topology: &str, dt: f64) -> Result<(), AssemblyError> {
    let (lo, hi) = TIME_STEP_RANGE_S;
    if dt.is_finite() && (lo..=hi).contains(&dt) {
        Ok(())
    } else {
        Err(AssemblyError::Invalid(format!(
            "topology {}: time_step_s must lie in {}..{} s, found {}",
            plant_core::text::clip(topology),
            num(lo),
            num(hi),
            num(dt)
        )))
    }
}

/// The number of steps of `dt` that cover `duration_s` from its start to its end (both
/// steps included: `floor(duration / dt) + 1`), computed without overflow, and refused when
/// above `max_steps`. `cause` says what sets the duration (`the log a.csv: rows 2 to 9000,
/// 900 s`), for the message.
pub fn step_count(
    duration_s: f64,
    dt: f64,
    max_steps: u64,
    cause: impl FnOnce() -> String,
) -> Result<u64, AssemblyError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(AssemblyError::Invalid(format!(
            "the step must be positive, found {} s",
            num(dt)
        )));
    }
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        return Err(AssemblyError::Invalid(format!(
            "{}: the duration {} s is not a finite time",
            cause(),
            num(duration_s)
        )));
    }
    let ratio = duration_s / dt + 1e-9;
    // 2^53: beyond it an f64 no longer counts steps exactly (and the cast would saturate).
    let exact = ratio < 9.007_199_254_740_992e15;
    let steps = if exact {
        (ratio.floor() as u64).checked_add(1)
    } else {
        None
    };
    match steps {
        Some(n) if n <= max_steps => Ok(n),
        _ => Err(AssemblyError::TooManySteps {
            steps: if exact {
                format!("{}", ratio.floor() as u64 + 1)
            } else if ratio.is_finite() {
                num(ratio.floor())
            } else {
                "more than 1e308".into()
            },
            dt: num(dt),
            limit: max_steps,
            cause: cause(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_counts_are_checked() {
        assert_eq!(
            step_count(1369.0, 0.01, MAX_STEPS, String::new).unwrap(),
            136_901
        );
        assert_eq!(step_count(0.0, 0.01, MAX_STEPS, String::new).unwrap(), 1);
        let e = step_count(1e308, 0.01, MAX_STEPS, || "a log".into()).unwrap_err();
        assert!(matches!(e, AssemblyError::TooManySteps { .. }), "{e}");
        assert!(
            e.to_string().contains("a log") && e.to_string().contains("--max-steps"),
            "{e}"
        );
        let e = step_count(1e6, 0.01, MAX_STEPS, || "x".into()).unwrap_err();
        assert!(e.to_string().contains("100000001 steps"), "{e}");
        assert!(step_count(1e6, 0.01, 200_000_000, String::new).is_ok());
        assert!(step_count(f64::NAN, 0.01, MAX_STEPS, String::new).is_err());
        assert!(step_count(-1.0, 0.01, MAX_STEPS, String::new).is_err());
        assert!(step_count(1.0, 0.0, MAX_STEPS, String::new).is_err());
        assert!(check_time_step("t", 1e-9).is_err());
        assert!(check_time_step("t", 0.01).is_ok());
        assert!(check_time_step("t", f64::INFINITY).is_err());
    }
}
