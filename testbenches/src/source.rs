//! A measured [`Log`] as the signal source of an assembly's external inputs.

use std::sync::Arc;

use plant_core::{units, Quantity};
use plant_data::Log;
use plant_vehicle_assembly::{Series, SignalSource};

/// Feeds external inputs from a log (canonical units converted to the bus unit).
pub struct LogSource<'a> {
    log: &'a Log,
    time: Arc<[f64]>,
}

impl<'a> LogSource<'a> {
    /// A source over `log`.
    pub fn new(log: &'a Log) -> Self {
        LogSource {
            log,
            time: Arc::from(log.time.clone()),
        }
    }
}

impl SignalSource for LogSource<'_> {
    fn series(
        &self,
        signal: &str,
        expected: Quantity,
    ) -> Result<Option<(Series, Quantity)>, String> {
        let Some(col) = self.log.column(signal) else {
            return Ok(None);
        };
        let quantity = col.quantity.unwrap_or(expected);
        let conv = units::conversion(quantity, &col.unit).ok_or_else(|| {
            if col.unit.is_empty() {
                format!(
                    "column {signal} of {} has no unit: give it in the header ({signal}[{}])",
                    self.log.source,
                    expected.bus_unit()
                )
            } else {
                format!(
                    "column {signal} of {} has unit \"{}\", which is not a unit of {}",
                    self.log.source,
                    col.unit,
                    quantity.name()
                )
            }
        })?;
        let values: Vec<f64> = col.values.iter().map(|&v| conv.to_bus(v)).collect();
        Ok(Series::new(self.time.clone(), Arc::from(values)).map(|s| (s, quantity)))
    }

    fn to_bus(&self, signal: &str, quantity: Quantity, value: f64) -> Result<f64, String> {
        let unit = plant_data::signal(signal)
            .map(|s| s.unit)
            .unwrap_or_else(|| quantity.bus_unit());
        let conv = units::conversion(quantity, unit).ok_or_else(|| {
            format!(
                "signal {signal} (unit {unit}) cannot feed a {} input",
                quantity.name()
            )
        })?;
        Ok(conv.to_bus(value))
    }
}
