//! Ready-made observers: one that sees nothing, and any closure over the world.

use crate::world::{Observer, World};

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
