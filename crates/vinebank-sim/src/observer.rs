//! The observer hook.

use crate::world::World;

/// Sees the world after every step; must not change it.
pub trait Observer {
    /// Called after each control step with read access to everything.
    fn on_step(&mut self, world: &World);

    /// Runs the coordinator's tick; an observer at the edge may time it
    /// (the world itself reads no clock). Must call `tick` exactly once.
    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        tick();
    }
}

/// Observes nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn on_step(&mut self, _world: &World) {}
}

impl<F: FnMut(&World)> Observer for F {
    fn on_step(&mut self, world: &World) {
        self(world);
    }
}
