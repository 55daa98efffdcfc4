//! 1C constant-current discharge of the reference pack (96s1p, 30.5 Ah) at 25 degC with the
//! plain API: prints SOC, terminal voltage, cell temperature and polarisation every 60 s.
//!
//! Run with `cargo run -p plant-ess --example pack_discharge`.

use plant_ess::Pack;

fn main() -> Result<(), plant_core::ParamError> {
    let json = include_str!("../../data/reference/wsu_p2/ess.json");
    let mut pack = Pack::from_json_str(json)?;
    let ambient_k = 298.15;
    pack.reset_with_ambient(ambient_k); // B7: cells start at the ambient
    let current_a = pack.params().cell_capacity_ah * pack.cells_parallel(); // 1C, A
    let dt = 0.1;
    let steps_per_print = (60.0 / dt) as usize;
    println!(
        "{:>6} {:>8} {:>9} {:>8} {:>8} {:>8}",
        "t [s]", "SOC [%]", "V [V]", "T [degC]", "V1 [mV]", "Q [W]"
    );
    let mut k = 0usize;
    // Discharge at 1C until the cell reaches 3.0 V or 5 % SOC.
    loop {
        let v = pack.terminal_voltage(current_a);
        if k % steps_per_print == 0 {
            println!(
                "{:>6.0} {:>8.3} {:>9.3} {:>8.3} {:>8.3} {:>8.1}",
                k as f64 * dt,
                pack.soc_pct(),
                v,
                pack.cell_temp_degc(),
                1e3 * pack.polarisation_voltages()[0],
                pack.heat(current_a)
            );
        }
        if v < 3.0 * pack.cells_series() || pack.soc_pct() < 5.0 {
            break;
        }
        pack.step(dt, current_a, ambient_k);
        k += 1;
    }
    let l = pack.ledger();
    println!(
        "energy: chemical {:.3} kWh, terminal {:.3} kWh, dissipated {:.1} Wh, in RC {:.1} Wh",
        l.chemical_j / 3.6e6,
        l.terminal_j / 3.6e6,
        l.joule_j / 3600.0,
        pack.stored_rc_energy_j() / 3600.0
    );
    Ok(())
}
