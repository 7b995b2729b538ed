//! The relay's commands to the render ranks, sent without blocking.
//!
//! A blocking send larger than MPI's eager limit (4 KiB in OpenMPI's shared
//! memory transport; a rendering with a long transfer function is larger)
//! waits until the receiver matches it. A render rank may at that moment be
//! blocked itself, sending pixels to the relay, and then both would wait
//! forever. So the relay's MPI thread never blocks on a send: each render
//! rank has at most one command in flight and one waiting, and a newer
//! command replaces the waiting one. Only the newest view matters, and
//! nothing replaces a shutdown: memory stays bounded under a storm of view
//! changes.

use crate::in_flight::InFlight;
use crate::{tag, Command, Job};

/// One render rank's commands.
#[derive(Default)]
struct Mailbox {
    in_flight: Option<InFlight>,
    waiting: Option<Command>,
    /// The rank has said goodbye: nothing more goes to it.
    left: bool,
}

impl Mailbox {
    /// `command` replaces the one waiting: only the newest view matters.
    /// Nothing replaces a shutdown, and a rank that left gets only that:
    /// it waits for it, so that no send to it is pending at MPI_Finalize.
    fn queue(&mut self, command: &Command) {
        let shutdown = *command == Command::Shutdown;
        if self.waiting != Some(Command::Shutdown) && (shutdown || !self.left) {
            self.waiting = Some(command.clone());
        }
    }
}

/// Commands for every render rank, each delivered in order, without the
/// relay ever waiting for a rank.
pub struct CommandSender<'j> {
    job: &'j Job,
    /// Index `r`: render rank `r + 1`.
    mailboxes: Vec<Mailbox>,
}

impl<'j> CommandSender<'j> {
    pub fn new(job: &'j Job) -> Self {
        Self {
            job,
            mailboxes: (1..job.size).map(|_| Mailbox::default()).collect(),
        }
    }

    /// Queues `command` for every render rank, replacing one still waiting
    /// (but never a shutdown), and starts what can be started.
    pub fn send_to_all(&mut self, command: &Command) {
        for mailbox in &mut self.mailboxes {
            mailbox.queue(command);
        }
        self.progress();
    }

    /// Starts each waiting command whose rank has taken the previous one;
    /// returns whether every command has been delivered. Never blocks.
    pub fn progress(&mut self) -> bool {
        let mut delivered = true;
        for (index, mailbox) in self.mailboxes.iter_mut().enumerate() {
            if mailbox.in_flight.as_mut().is_some_and(|f| !f.is_done()) {
                delivered = false;
                continue;
            }
            mailbox.in_flight = mailbox.waiting.take().map(|command| {
                let bytes = serde_json::to_vec(&command).expect("commands serialize");
                InFlight::start(self.job, index as i32 + 1, tag::COMMAND, bytes)
            });
            delivered &= mailbox.in_flight.is_none();
        }
        delivered
    }

    /// `rank` has said goodbye (its last message): no more views go to it.
    /// A send to it still in flight stays so (the rank takes every command
    /// until its shutdown), because MPI forbids a pending request at
    /// MPI_Finalize.
    pub fn rank_left(&mut self, rank: i32) {
        let mailbox = &mut self.mailboxes[rank as usize - 1];
        mailbox.left = true;
        if mailbox.waiting != Some(Command::Shutdown) {
            mailbox.waiting = None;
        }
    }

    /// The render ranks that have not said goodbye yet.
    pub fn staying(&self) -> Vec<i32> {
        (1..)
            .zip(&self.mailboxes)
            .filter(|(_, mailbox)| !mailbox.left)
            .map(|(rank, _)| rank)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn render(epoch: u64) -> Command {
        Command::Render {
            epoch,
            view: protocol::View {
                camera: protocol::Camera {
                    eye: [2.0, 1.5, 2.5],
                    target: [0.5; 3],
                    up: [0.0, 1.0, 0.0],
                    vertical_fov_deg: 26.0,
                    orthographic_height: None,
                },
                width: 64,
                height: 64,
                pixel_format: Default::default(),
            },
            rendering: protocol::Rendering::default(),
            selector: protocol::order::Selector::Shuffled,
        }
    }

    #[test]
    fn the_newest_command_waits_and_a_shutdown_stays() {
        let mut mailbox = Mailbox::default();
        mailbox.queue(&render(1));
        mailbox.queue(&render(2));
        assert_eq!(mailbox.waiting, Some(render(2)));
        mailbox.queue(&Command::Shutdown);
        mailbox.queue(&render(3));
        assert_eq!(mailbox.waiting, Some(Command::Shutdown));
        let mut left = Mailbox {
            left: true,
            ..Mailbox::default()
        };
        left.queue(&render(4));
        assert_eq!(left.waiting, None);
        // A rank that left still gets its shutdown: it waits for it.
        left.queue(&Command::Shutdown);
        assert_eq!(left.waiting, Some(Command::Shutdown));
    }
}
