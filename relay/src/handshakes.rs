//! Connections that have not authenticated yet. They hold no viewer slot:
//! a viewer slot is taken only once the token matched, so idle or hostile
//! connections cannot lock viewers out. Those still in their handshake are
//! bounded in total and per peer address; when a bound is reached, the
//! *oldest* pending handshake (of that peer, or of all) is evicted to make
//! room. A real viewer completes its handshake within a round trip, so to
//! keep one out a flood would have to open connections faster than that,
//! and the relay's memory stays bounded whatever the flood does.
//!
//! On loopback every local user has the same peer address, so there the
//! total bound, the eviction and the handshake deadline are what protect
//! viewers; the per-peer bound matters with `--allow-remote`.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use tokio::sync::oneshot;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HandshakeLimits {
    /// Most connections in their handshake at once.
    pub total: usize,
    /// Most from one peer address.
    pub per_peer: usize,
}

struct Pending {
    id: u64,
    peer: String,
    evict: oneshot::Sender<()>,
}

#[derive(Default)]
struct State {
    next_id: u64,
    /// Oldest first.
    pending: VecDeque<Pending>,
}

pub struct Handshakes {
    limits: HandshakeLimits,
    state: Mutex<State>,
}

/// A connection's place among the pending handshakes; leaving it (drop)
/// frees the place. `evicted` fires when a newer connection took it.
pub struct Ticket {
    id: u64,
    pool: Arc<Handshakes>,
    pub evicted: oneshot::Receiver<()>,
}

impl Handshakes {
    pub fn new(limits: HandshakeLimits) -> Arc<Self> {
        Arc::new(Self {
            limits,
            state: Mutex::default(),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // A poisoned lock means a panic elsewhere, which aborts the process.
        self.state.lock().expect("handshakes lock")
    }

    /// Registers a new connection from `peer`, evicting the oldest pending
    /// ones that would put it over a limit.
    pub fn enter(self: &Arc<Self>, peer: &str) -> Ticket {
        let mut state = self.lock();
        let from_peer = state.pending.iter().filter(|p| p.peer == peer).count();
        if from_peer >= self.limits.per_peer {
            if let Some(at) = state.pending.iter().position(|p| p.peer == peer) {
                let _ = state.pending.remove(at).map(|p| p.evict.send(()));
            }
        }
        if state.pending.len() >= self.limits.total {
            let _ = state.pending.pop_front().map(|p| p.evict.send(()));
        }
        let (evict, evicted) = oneshot::channel();
        let id = state.next_id;
        state.next_id += 1;
        state.pending.push_back(Pending {
            id,
            peer: peer.to_string(),
            evict,
        });
        Ticket {
            id,
            pool: self.clone(),
            evicted,
        }
    }

    /// Connections in their handshake now.
    pub fn len(&self) -> usize {
        self.lock().pending.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl Drop for Ticket {
    fn drop(&mut self) {
        self.pool.lock().pending.retain(|p| p.id != self.id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn evicted(ticket: &mut Ticket) -> bool {
        ticket.evicted.try_recv().is_ok()
    }

    #[test]
    fn the_oldest_pending_handshake_makes_room_for_a_new_one() {
        let pool = Handshakes::new(HandshakeLimits {
            total: 3,
            per_peer: 2,
        });
        let mut a1 = pool.enter("a");
        let mut a2 = pool.enter("a");
        // A third from "a" evicts its oldest, a1.
        let mut a3 = pool.enter("a");
        assert!(evicted(&mut a1) && !evicted(&mut a2) && !evicted(&mut a3));
        drop(a1);
        assert_eq!(pool.len(), 2);
        let mut b1 = pool.enter("b");
        assert_eq!(pool.len(), 3);
        // Full: the next evicts the oldest of all, a2.
        let mut c1 = pool.enter("c");
        assert!(evicted(&mut a2) && !evicted(&mut a3) && !evicted(&mut b1));
        drop(a2);
        drop(c1.evicted.try_recv());
        // Leaving frees the place: nothing more is evicted.
        drop(a3);
        let mut d1 = pool.enter("d");
        assert!(!evicted(&mut b1) && !evicted(&mut d1));
        assert_eq!(pool.len(), 3);
    }

    #[test]
    fn a_flood_keeps_the_pool_bounded() {
        let pool = Handshakes::new(HandshakeLimits {
            total: 16,
            per_peer: 8,
        });
        let tickets: Vec<Ticket> = (0..10_000).map(|_| pool.enter("127.0.0.1")).collect();
        assert_eq!(pool.len(), 8);
        let live = tickets
            .into_iter()
            .filter_map(|mut t| (!evicted(&mut t)).then_some(t));
        assert_eq!(live.count(), 8);
    }
}
