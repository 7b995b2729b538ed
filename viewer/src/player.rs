//! The slice player: it steps one non-volume axis's slice value from where
//! it is to 1 in a number of steps, a new step once the frame of the
//! current one is on screen (complete, or a chosen share of it). It only
//! decides *when* and *which value*; the window sends the value as any
//! rendering change. It stops at 1 unless it loops (from 0).
//!
//! A step counts as shown only by a frame that started after the step was
//! sent (a newer epoch) and whose reduction fixes the axis at the step's
//! value: the frame of an older epoch, or one that another viewer's change
//! started meanwhile, never advances it.

/// Steps at first: from 0, 0, 1/15, ..., 1.
pub const DEFAULT_STEPS: u32 = 16;

/// The most steps the step count takes (a step restarts the frame: more
/// would only wait longer for the same picture).
pub const MAX_STEPS: u32 = 1000;

/// How close a frame's slice value must be to the step's to be its frame
/// (the value travels as JSON and back).
const SAME_VALUE: f64 = 1e-9;

/// What the window shows: the frame whose preview is the texture on
/// screen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shown {
    pub epoch: u64,
    /// The played axis's slice value in that frame's reduction (`None`: the
    /// axis is not a slice there).
    pub slice: Option<f64>,
    /// The share of the frame's pixels in the preview on screen, 0 to 1.
    pub fraction: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Stage {
    /// The step's value is still to be sent.
    Send,
    /// Sent when the newest frame was `after` (`None`: no frame yet):
    /// only a later one can show it.
    Waiting { after: Option<u64> },
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Playing {
    /// The value of step 0: where the axis was when Play was pressed (0
    /// once it loops).
    from: f64,
    step: u32,
    stage: Stage,
}

/// The player's settings and where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Player {
    /// The axis of the data it steps (a slice or marginal axis).
    pub axis: usize,
    /// How many values it takes, the first and `1` included (at least 2).
    pub steps: u32,
    /// The share of a frame, in percent, that must be on screen before the
    /// next step (100: the complete frame).
    pub advance_at: f64,
    /// After the step at 1, start again at 0 (else stop there).
    pub looping: bool,
    playing: Option<Playing>,
}

impl Default for Player {
    fn default() -> Self {
        Self {
            axis: 3,
            steps: DEFAULT_STEPS,
            advance_at: 100.0,
            looping: false,
            playing: None,
        }
    }
}

impl Player {
    /// Starts at `current`, the axis's slice value being shown or steered
    /// to, and steps from there to 1. That first step is already asked
    /// for, so nothing is sent: it is done once a frame at `current` is
    /// on screen. An axis at 1 already, or not a slice (`None`), plays
    /// from 0, which the window sends with its next [`Player::next`].
    pub fn play(&mut self, current: Option<f64>) {
        let (from, stage) = match current {
            Some(value) if (0.0..1.0).contains(&value) => (value, Stage::Waiting { after: None }),
            _ => (0.0, Stage::Send),
        };
        self.playing = Some(Playing {
            from,
            step: 0,
            stage,
        });
    }

    /// [`Player::play`] from the value `reduction` fixes the player's axis
    /// at, if it is a slice there.
    pub fn play_on(&mut self, reduction: &protocol::Reduction) {
        let current = match reduction.axes.get(self.axis) {
            Some(&protocol::rendering::AxisUse::Slice(value)) => Some(value),
            _ => None,
        };
        self.play(current);
    }

    pub fn stop(&mut self) {
        self.playing = None;
    }

    /// The connection was lost and is back: the step sent may never have
    /// reached the relay, so it is sent again (a step the relay refuses
    /// stops the player instead: the window calls [`Player::stop`]).
    pub fn resend(&mut self) {
        if let Some(playing) = &mut self.playing {
            playing.stage = Stage::Send;
        }
    }

    /// The step being shown or waited for, counted from 0.
    pub fn step(&self) -> Option<u32> {
        self.playing.map(|p| p.step)
    }

    /// The slice value of step `step` while playing: `from + (1 - from)
    /// step / (steps - 1)`, the last exactly 1.
    pub fn value(&self, step: u32) -> f64 {
        self.value_from(self.playing.map_or(0.0, |p| p.from), step)
    }

    fn value_from(&self, from: f64, step: u32) -> f64 {
        let last = self.steps.clamp(2, MAX_STEPS) - 1;
        match step >= last {
            true => 1.0,
            false => (from + (1.0 - from) * step as f64 / last as f64).clamp(0.0, 1.0),
        }
    }

    /// Once per UI frame: `newest` is the newest frame's epoch, `shown`
    /// what is on screen. A value to send for the axis when a step begins.
    pub fn next(&mut self, newest: Option<u64>, shown: Option<Shown>) -> Option<f64> {
        let playing = self.playing?;
        if playing.stage != Stage::Send && !self.shows(playing, shown) {
            return None;
        }
        let (from, step) = match playing.stage {
            Stage::Send => (playing.from, playing.step),
            Stage::Waiting { .. } if playing.step + 1 < self.steps.clamp(2, MAX_STEPS) => {
                (playing.from, playing.step + 1)
            }
            Stage::Waiting { .. } if self.looping => (0.0, 0),
            Stage::Waiting { .. } => {
                self.stop();
                return None;
            }
        };
        self.playing = Some(Playing {
            from,
            step,
            stage: Stage::Waiting { after: newest },
        });
        Some(self.value_from(from, step))
    }

    /// Whether `shown` is the frame of `playing`'s step, far enough along.
    fn shows(&self, playing: Playing, shown: Option<Shown>) -> bool {
        let (Stage::Waiting { after }, Some(shown)) = (playing.stage, shown) else {
            return false;
        };
        let later = after.is_none_or(|after| shown.epoch > after);
        let value = self.value(playing.step);
        let same = shown.slice.is_some_and(|v| (v - value).abs() <= SAME_VALUE);
        let enough = shown.fraction >= (self.advance_at / 100.0).clamp(0.0, 1.0);
        later && same && enough
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(epoch: u64, slice: f64, fraction: f64) -> Option<Shown> {
        Some(Shown {
            epoch,
            slice: Some(slice),
            fraction,
        })
    }

    fn player(steps: u32) -> Player {
        Player {
            steps,
            ..Player::default()
        }
    }

    #[test]
    fn steps_run_from_0_to_1_and_stop_there() {
        let mut player = player(3);
        assert_eq!(
            player.next(Some(1), shown(1, 0.5, 1.0)),
            None,
            "not playing"
        );
        player.play(None);
        assert_eq!(player.next(Some(1), shown(1, 0.5, 1.0)), Some(0.0));
        // Sent: nothing more until its frame is shown.
        assert_eq!(player.next(Some(1), shown(1, 0.5, 1.0)), None);
        assert_eq!(player.next(Some(2), shown(2, 0.0, 1.0)), Some(0.5));
        assert_eq!(player.next(Some(3), shown(3, 0.5, 1.0)), Some(1.0));
        assert_eq!(player.step(), Some(2));
        assert_eq!(player.next(Some(4), shown(4, 1.0, 1.0)), None);
        assert_eq!(player.step(), None, "stopped at 1");
    }

    #[test]
    fn after_a_reconnection_the_step_is_sent_again() {
        let mut player = player(3);
        player.play(None);
        assert_eq!(player.next(Some(1), shown(1, 0.5, 1.0)), Some(0.0));
        assert_eq!(player.next(Some(2), shown(2, 0.0, 1.0)), Some(0.5));
        player.resend();
        assert_eq!(player.next(Some(2), shown(2, 0.0, 1.0)), Some(0.5));
        assert_eq!(player.next(Some(2), shown(2, 0.0, 1.0)), None);
        assert_eq!(player.next(Some(3), shown(3, 0.5, 1.0)), Some(1.0));
    }

    #[test]
    fn a_looping_player_starts_again_at_0() {
        let mut player = Player {
            looping: true,
            ..player(2)
        };
        player.play(None);
        assert_eq!(player.next(None, None), Some(0.0));
        assert_eq!(player.next(Some(1), shown(1, 0.0, 1.0)), Some(1.0));
        assert_eq!(player.next(Some(2), shown(2, 1.0, 1.0)), Some(0.0));
        assert_eq!(player.step(), Some(0));
    }

    #[test]
    fn it_waits_for_the_frame_of_its_step_to_be_shown() {
        let mut player = player(16);
        player.play(None);
        assert_eq!(player.next(Some(7), shown(7, 0.3, 1.0)), Some(0.0));
        // The step's frame has started but its preview is not on screen:
        // what is shown is still the older frame.
        assert_eq!(player.next(Some(8), shown(7, 0.3, 1.0)), None);
        // Its frame, not yet complete.
        assert_eq!(player.next(Some(8), shown(8, 0.0, 0.99)), None);
        // A frame of another value (another viewer's change) is not it.
        assert_eq!(player.next(Some(9), shown(9, 0.7, 1.0)), None);
        // An axis that is not a slice there is not it either.
        let marginal = Some(Shown {
            epoch: 9,
            slice: None,
            fraction: 1.0,
        });
        assert_eq!(player.next(Some(9), marginal), None);
        assert_eq!(player.step(), Some(0));
        assert_eq!(player.next(Some(10), shown(10, 0.0, 1.0)), Some(1.0 / 15.0));
    }

    #[test]
    fn a_frame_of_an_older_epoch_never_advances_it() {
        let mut player = player(4);
        player.play(None);
        assert_eq!(player.next(Some(5), shown(5, 0.0, 1.0)), Some(0.0));
        // Epoch 5 already had the value 0, but it started before the step
        // was sent: only a later frame shows the step.
        assert_eq!(player.next(Some(5), shown(5, 0.0, 1.0)), None);
        assert_eq!(player.next(Some(6), shown(4, 0.0, 1.0)), None);
        assert_eq!(player.next(Some(6), shown(6, 0.0, 1.0)), Some(1.0 / 3.0));
        // The next step waits for a frame after epoch 6.
        assert_eq!(player.next(Some(6), shown(6, 1.0 / 3.0, 1.0)), None);
        assert_eq!(
            player.next(Some(7), shown(7, 1.0 / 3.0, 1.0)),
            Some(2.0 / 3.0)
        );
    }

    #[test]
    fn it_may_advance_once_a_share_of_the_frame_is_on_screen() {
        let mut player = Player {
            advance_at: 25.0,
            ..player(16)
        };
        player.play(None);
        assert_eq!(player.next(Some(1), None), Some(0.0));
        assert_eq!(player.next(Some(2), shown(2, 0.0, 0.2)), None);
        assert_eq!(player.next(Some(2), shown(2, 0.0, 0.25)), Some(1.0 / 15.0));
    }

    #[test]
    fn stop_stops_and_play_starts_again_at_0() {
        let mut player = player(16);
        player.play(None);
        player.next(Some(1), None);
        player.next(Some(2), shown(2, 0.0, 1.0));
        assert_eq!(player.step(), Some(1));
        player.stop();
        assert_eq!(player.next(Some(3), shown(3, 1.0 / 15.0, 1.0)), None);
        player.play(None);
        assert_eq!(player.next(Some(3), None), Some(0.0));
    }

    /// Play at 0.25 takes the frame on screen as its first step (nothing
    /// sent) and steps from there to 1 in the other 15, each once its
    /// frame is complete; then it stops.
    #[test]
    fn play_starts_at_the_current_value_and_steps_to_1() {
        let mut player = player(16);
        player.play(Some(0.25));
        assert_eq!(player.step(), Some(0));
        assert_eq!(player.value(0), 0.25);
        // The current frame, not yet complete: nothing to send.
        assert_eq!(player.next(Some(4), shown(4, 0.25, 0.5)), None);
        let mut epoch = 4;
        let mut value = 0.25;
        for step in 1..16 {
            let next = player.next(Some(epoch), shown(epoch, value, 1.0));
            let expected = 0.25 + 0.75 * step as f64 / 15.0;
            let sent = next.unwrap_or_else(|| panic!("step {step} not sent"));
            assert!((sent - expected).abs() < 1e-12, "step {step}: {sent}");
            assert_eq!(player.step(), Some(step));
            epoch += 1;
            value = sent;
        }
        assert_eq!(value, 1.0, "the last step is 1 exactly");
        assert_eq!(player.next(Some(epoch), shown(epoch, 1.0, 1.0)), None);
        assert_eq!(player.step(), None, "stopped at 1");
    }

    /// An axis at 1 already, or not a slice, plays from 0 (sent first).
    #[test]
    fn play_at_the_end_or_of_a_marginal_starts_from_0() {
        for current in [Some(1.0), None] {
            let mut player = player(3);
            player.play(current);
            assert_eq!(player.next(Some(1), shown(1, 1.0, 1.0)), Some(0.0));
            assert_eq!(player.next(Some(2), shown(2, 0.0, 1.0)), Some(0.5));
        }
    }

    /// A looping player that started at 0.5 loops over all of [0, 1].
    #[test]
    fn a_loop_from_the_current_value_starts_again_at_0() {
        let mut player = Player {
            looping: true,
            ..player(3)
        };
        player.play(Some(0.5));
        assert_eq!(player.next(Some(1), shown(1, 0.5, 1.0)), Some(0.75));
        assert_eq!(player.next(Some(2), shown(2, 0.75, 1.0)), Some(1.0));
        assert_eq!(player.next(Some(3), shown(3, 1.0, 1.0)), Some(0.0));
        assert_eq!(player.next(Some(4), shown(4, 0.0, 1.0)), Some(0.5));
    }

    #[test]
    fn values_stay_in_0_1_for_any_step_count() {
        for steps in [0, 1, 2, 16, MAX_STEPS, u32::MAX] {
            let player = player(steps);
            assert_eq!(player.value(0), 0.0, "{steps}");
            assert_eq!(player.value(u32::MAX), 1.0, "{steps}");
        }
        assert_eq!(player(5).value(2), 0.5);
    }
}
