//! Prints the evaluation schedule of a shipped vehicle (which outputs are computed when, and
//! the algebraic loops): `cargo run --example schedule -- wsu_p2`.

use plant_testbenches::{resolver::Resolver, run::load_vehicle};
use plant_vehicle_assembly::{Assembly, BuildOptions, NoSignals};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "wsu_p2".into());
    let mut topo = load_vehicle(&name)?;
    // Closed-loop inputs normally come from a cycle: give them defaults here.
    for b in &mut topo.inputs {
        b.default.get_or_insert(0.0);
    }
    let asm = Assembly::build(&topo, &Resolver, &NoSignals, &BuildOptions::default())?;
    println!("{}", asm.schedule_summary().replace(", ", "\n"));
    Ok(())
}
