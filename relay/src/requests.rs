//! What the viewers ask of the MPI side, coalesced: at most one view change
//! waits, and a newer one replaces it. Only the newest view can matter (each
//! epoch replaces the last one for every viewer), so however fast clients
//! send, the relay holds one pending request, not a queue that grows.
//!
//! Before that slot, each client has one of its own ([`ClientChanges`]):
//! its newest change waiting for its order to be resolved, so that a client
//! sending many new sizes replaces its own older ones instead of queueing
//! them, in front of other clients' changes, on the order's resolution.

use protocol::message::ViewChange;
use protocol::order::Slots;
use protocol::{Rendering, View};
use std::sync::{Mutex, MutexGuard};

/// One client's view changes that wait to be resolved: at most one, the
/// newest. A newer change without a rendering ("keep the current one")
/// keeps the rendering of the one it replaces, which never reached the
/// ranks.
#[derive(Default)]
pub struct ClientChanges {
    waiting: Mutex<Option<ViewChange>>,
}

impl ClientChanges {
    pub fn put(&self, newer: ViewChange) {
        let mut waiting = self.waiting.lock().expect("client changes lock");
        let rendering = match waiting.take() {
            Some(older) if newer.rendering.is_none() => older.rendering,
            _ => newer.rendering,
        };
        *waiting = Some(ViewChange { rendering, ..newer });
    }

    pub fn take(&self) -> Option<ViewChange> {
        self.waiting.lock().expect("client changes lock").take()
    }
}

/// A view change ready for the ranks: checked, with the rendering it is to
/// use and its assignment already resolved (off the MPI thread: resolving
/// the default selector for a new image size is O(pixels)).
#[derive(Clone, Debug)]
pub struct ViewRequest {
    pub view: View,
    pub rendering: Rendering,
    pub slots: Slots,
}

/// What the cluster loop is to do next (one at a time: its size does not
/// matter).
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum ToCluster {
    ViewChange(ViewRequest),
    Shutdown,
}

struct Pending {
    view_change: Option<ViewRequest>,
    /// The rendering of the newest request: what "keep the current
    /// rendering" means for the next one, whether or not the cluster loop
    /// has taken the older ones yet.
    newest_rendering: Rendering,
    shutdown: bool,
}

/// The one slot between the clients and the cluster loop.
pub struct Requests {
    pending: Mutex<Pending>,
}

impl Requests {
    pub fn new(first_rendering: Rendering) -> Self {
        Self {
            pending: Mutex::new(Pending {
                view_change: None,
                newest_rendering: first_rendering,
                shutdown: false,
            }),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Pending> {
        // A poisoned lock means a panic elsewhere, which aborts the process.
        self.pending.lock().expect("requests lock")
    }

    /// Puts `view` with `rendering` (`None`: the newest one) in place of
    /// the waiting view change, if `check` accepts the pair that would
    /// then render; otherwise leaves everything as it was and says why.
    pub fn submit(
        &self,
        view: View,
        rendering: Option<Rendering>,
        slots: Slots,
        check: impl FnOnce(&View, &Rendering) -> Result<(), String>,
    ) -> Result<(), String> {
        let mut pending = self.lock();
        let rendering = rendering.unwrap_or_else(|| pending.newest_rendering.clone());
        check(&view, &rendering)?;
        pending.newest_rendering = rendering.clone();
        pending.view_change = Some(ViewRequest {
            view,
            rendering,
            slots,
        });
        Ok(())
    }

    /// The rendering a change without one would render with now.
    pub fn newest_rendering(&self) -> Rendering {
        self.lock().newest_rendering.clone()
    }

    pub fn shutdown(&self) {
        self.lock().shutdown = true;
    }

    /// The next thing to do, a shutdown before anything else. Never blocks
    /// for longer than a move.
    pub fn take(&self) -> Option<ToCluster> {
        let mut pending = self.lock();
        if pending.shutdown {
            return Some(ToCluster::Shutdown);
        }
        pending.view_change.take().map(ToCluster::ViewChange)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::order::Selector;
    use protocol::Camera;

    fn view(width: u32) -> View {
        View {
            camera: Camera {
                eye: [2.0, 1.5, 2.5],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 26.0,
                orthographic_height: None,
            },
            width,
            height: 8,
            pixel_format: Default::default(),
        }
    }

    fn submit(requests: &Requests, width: u32, tolerance: Option<f64>) -> Result<(), String> {
        let rendering = tolerance.map(|tolerance| Rendering {
            tolerance,
            ..Rendering::default()
        });
        let slots = Slots::new(width, 8, 2, Selector::Shuffled);
        // A budget: tolerance 13 may not render wider than 500 pixels.
        requests.submit(view(width), rendering, slots, |view, rendering| {
            match rendering.tolerance == 13.0 && view.width > 500 {
                true => Err("over budget".into()),
                false => Ok(()),
            }
        })
    }

    fn taken(requests: &Requests) -> Option<(u32, f64)> {
        match requests.take()? {
            ToCluster::ViewChange(r) => Some((r.view.width, r.rendering.tolerance)),
            ToCluster::Shutdown => None,
        }
    }

    #[test]
    fn a_flood_of_view_changes_leaves_one_the_newest_with_the_newest_rendering() {
        let requests = Requests::new(Rendering::default());
        for width in 1..=100_000 {
            let tolerance = (width % 1000 == 7).then_some(width as f64);
            submit(&requests, width, tolerance).unwrap();
        }
        // The last rendering sent came with width 99007.
        assert_eq!(taken(&requests), Some((100_000, 99_007.0)));
        assert!(requests.take().is_none(), "nothing else waits");
        // Taken or not, "keep the rendering" means the newest one.
        submit(&requests, 5, None).unwrap();
        assert_eq!(taken(&requests), Some((5, 99_007.0)));
    }

    #[test]
    fn the_check_sees_the_rendering_that_would_render_and_a_refusal_changes_nothing() {
        let requests = Requests::new(Rendering::default());
        submit(&requests, 400, Some(13.0)).unwrap();
        // Wider, keeping tolerance 13 (not yet taken): over budget.
        assert_eq!(submit(&requests, 600, None), Err("over budget".into()));
        assert_eq!(taken(&requests), Some((400, 13.0)));
        assert_eq!(submit(&requests, 600, None), Err("over budget".into()));
        submit(&requests, 600, Some(1.0)).unwrap();
        assert_eq!(taken(&requests), Some((600, 1.0)));
    }

    #[test]
    fn a_clients_newest_change_replaces_its_waiting_one_and_keeps_its_rendering() {
        let changes = ClientChanges::default();
        assert!(changes.take().is_none());
        let change = |width: u32, tolerance: Option<f64>| ViewChange {
            view: view(width),
            rendering: tolerance.map(|tolerance| Rendering {
                tolerance,
                ..Rendering::default()
            }),
        };
        let taken = |changes: &ClientChanges| {
            let change = changes.take()?;
            Some((change.view.width, change.rendering.map(|r| r.tolerance)))
        };
        // A thousand new sizes while one resolves: one waits, the newest.
        for width in 1..=1000 {
            changes.put(change(width, None));
        }
        assert_eq!(taken(&changes), Some((1000, None)));
        assert!(changes.take().is_none(), "taken: nothing waits");
        // A rendering, then drags that keep it: the rendering is not lost.
        changes.put(change(10, Some(3.0)));
        changes.put(change(11, None));
        changes.put(change(12, None));
        assert_eq!(taken(&changes), Some((12, Some(3.0))));
        // A newer rendering wins.
        changes.put(change(13, Some(3.0)));
        changes.put(change(14, Some(5.0)));
        assert_eq!(taken(&changes), Some((14, Some(5.0))));
    }

    #[test]
    fn a_shutdown_comes_first_and_stays() {
        let requests = Requests::new(Rendering::default());
        submit(&requests, 5, None).unwrap();
        requests.shutdown();
        submit(&requests, 6, None).unwrap();
        assert!(matches!(requests.take(), Some(ToCluster::Shutdown)));
        assert!(matches!(requests.take(), Some(ToCluster::Shutdown)));
    }
}
