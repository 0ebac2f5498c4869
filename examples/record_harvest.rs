//! Record the first simulated minute of a harvest for Rerun from your own
//! code: a `BankView` on a file, a `SimRecorder` as the world's observer.
//! Open the result with `rerun harvest-minute.rrd` (`pip install rerun-sdk==0.36.3`).
//!
//! `cargo run -p vinebank-examples --example record_harvest [-- OUT.rrd]`

use vinebank_config::BankConfig;
use vinebank_sim::{SimOptions, World};
use vinebank_view::{BankView, SimRecorder, ViewClock, ViewSink};

fn main() -> Result<(), vinebank_view::ViewError> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "harvest-minute.rrd".to_owned());
    let mut world = World::new(BankConfig::embedded_default(), SimOptions { seed: 1, duration_s: Some(60.0) });
    let view = BankView::open(&ViewSink::File(out.clone().into()), &world.bank, ViewClock::Sim)?;
    let mut recorder = SimRecorder::new(view, &world, 30.0);
    while !world.done() {
        world.step(&mut recorder);
    }
    let stats = recorder.finish(&world)?;
    println!("{out}: {} frames, {} bodies, {} events; `rerun {out}` to look", stats.frames, stats.bodies, stats.events);
    Ok(())
}
