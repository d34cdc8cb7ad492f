//! Undo and redo of the user's edits: the marker roles and side, the picked marker set, the
//! reconstruction method and its switches, and the result edits. The app records a snapshot of
//! that state after each frame's commands ([`Session::record_undo`]); a snapshot that differs
//! from the last one is an undoable step. Snapshots are small (names, a few numbers, the edit
//! list), so no per-command inverse is needed and every way of changing them (widgets,
//! commands, keys) is covered alike.

use crate::app::commands::{Command, Role};
use crate::app::session::{Custom, JobKind, Session};
use crate::layout::Side;
use crate::method::Method;
use crate::method::edits::Edits;

/// Most steps kept; the oldest go first.
pub const UNDO_LEN: usize = 200;

/// A bounded undo stack of snapshots of `T`.
#[derive(Debug, Clone)]
pub struct UndoStack<T> {
    undo: Vec<T>,
    redo: Vec<T>,
    /// The state last recorded (what an undo steps back from).
    last: Option<T>,
}

impl<T> Default for UndoStack<T> {
    fn default() -> Self {
        UndoStack { undo: Vec::new(), redo: Vec::new(), last: None }
    }
}

impl<T: Clone + PartialEq> UndoStack<T> {
    /// Records `now`: when it differs from the last state recorded, the last becomes an undo
    /// step and the redo steps are dropped. Returns whether a step was added.
    pub fn record(&mut self, now: &T) -> bool {
        match &self.last {
            Some(l) if l == now => false,
            Some(_) => {
                let prev = self.last.replace(now.clone()).expect("checked");
                if self.undo.len() == UNDO_LEN {
                    self.undo.remove(0);
                }
                self.undo.push(prev);
                self.redo.clear();
                true
            }
            None => {
                self.last = Some(now.clone());
                false
            }
        }
    }

    /// Forgets every step; `now` is the new starting point.
    pub fn reset(&mut self, now: &T) {
        self.undo.clear();
        self.redo.clear();
        self.last = Some(now.clone());
    }

    /// The state to go back to from `now` (which becomes a redo step).
    pub fn undo(&mut self, now: &T) -> Option<T> {
        let back = self.undo.pop()?;
        self.redo.push(now.clone());
        self.last = Some(back.clone());
        Some(back)
    }

    /// The state undone last, to go forward to from `now`.
    pub fn redo(&mut self, now: &T) -> Option<T> {
        let fwd = self.redo.pop()?;
        self.undo.push(now.clone());
        self.last = Some(fwd.clone());
        Some(fwd)
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }
}

/// The undoable part of the session.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The loaded markers (a new data set starts a new history rather than an undo step).
    pub markers: Vec<String>,
    pub roles: Vec<(String, Role)>,
    pub preset: Option<String>,
    pub side: Side,
    pub picks: Vec<String>,
    pub method: Method,
    pub keep_captured: bool,
    pub scale_hand: bool,
    pub edits: Edits,
}

impl Session {
    /// The undoable state now.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            markers: self.data.roles.iter().map(|(n, _)| n.clone()).collect(),
            roles: self.data.roles.clone(),
            preset: self.data.preset.clone(),
            side: self.ui.side,
            picks: self.custom.picks.clone(),
            method: self.ui.method,
            keep_captured: self.ui.keep_captured,
            scale_hand: self.ui.scale_hand,
            edits: self.editing.edits.clone(),
        }
    }

    /// Records the state as an undo step when it changed (the app calls it after each frame's
    /// commands; other data, with other markers, starts a new history).
    pub fn record_undo(&mut self) {
        let now = self.snapshot();
        if self.undo.last.as_ref().is_some_and(|l| l.markers != now.markers) {
            self.undo.reset(&now);
        } else {
            self.undo.record(&now);
        }
    }

    /// Steps back one undo step ([`Command::Undo`]).
    pub fn undo(&mut self) {
        self.record_undo();
        let now = self.snapshot();
        match self.undo.undo(&now) {
            Some(s) => self.restore(s),
            None => self.info("undo: nothing to undo"),
        }
    }

    /// Steps forward one undone step ([`Command::Redo`]).
    pub fn redo(&mut self) {
        self.record_undo();
        let now = self.snapshot();
        match self.undo.redo(&now) {
            Some(s) => self.restore(s),
            None => self.info("redo: nothing to redo"),
        }
    }

    /// Puts the session in state `s`, rerunning what depends on the parts that change.
    fn restore(&mut self, s: Snapshot) {
        if s.side != self.ui.side {
            // the other hand's work comes back as it was left ([`crate::app::hands`])
            self.show_hand(s.side);
        }
        let now = self.snapshot();
        if s.roles != now.roles || s.side != now.side || s.preset != now.preset {
            self.data.roles = s.roles.clone();
            self.data.preset = s.preset.clone();
            self.ui.side = s.side;
            // the same as the role change being undone: the database no longer matches
            self.invalidate_db();
        }
        let method_changed =
            (s.method, s.keep_captured, s.scale_hand) != (now.method, now.keep_captured, now.scale_hand);
        self.ui.method = s.method;
        self.ui.keep_captured = s.keep_captured;
        self.ui.scale_hand = s.scale_hand;
        if method_changed && let Some(i) = self.selected_row {
            self.apply(Command::SelectRow(i));
            // SelectRow clears the picks; they are restored below
        }
        if s.picks != self.custom.picks || method_changed {
            self.custom = Custom { picks: s.picks.clone(), result: None };
            if s.picks.is_empty() {
                self.jobs.discard(JobKind::Custom);
                // the row's reconstruction is shown again: so is its fit
                self.start_fit();
            } else {
                self.start_recon(s.picks.clone(), true);
            }
        }
        if s.edits != self.editing.edits {
            self.editing.edits = s.edits.clone();
            self.reapply_edits();
        }
        // the restored state is the recorded one: not a new step
        self.undo.last = Some(self.snapshot());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_undo_and_redo_in_order_and_a_new_step_drops_the_redo() {
        let mut u = UndoStack::default();
        assert!(!u.record(&1));
        assert!(!u.record(&1), "an unchanged state is no step");
        assert!(u.record(&2));
        assert!(u.record(&3));
        assert_eq!(u.undo(&3), Some(2));
        assert_eq!(u.undo(&2), Some(1));
        assert_eq!(u.undo(&1), None);
        assert!(!u.record(&1), "the state undone to is not a new step");
        assert_eq!(u.redo(&1), Some(2));
        assert_eq!(u.redo(&2), Some(3));
        assert_eq!(u.redo(&3), None);
        assert_eq!(u.undo(&3), Some(2));
        assert!(u.record(&7), "a change after an undo");
        assert!(!u.can_redo(), "drops the redo steps");
        assert_eq!(u.undo(&7), Some(2));
        assert_eq!(u.undo(&2), Some(1));
        u.reset(&5);
        assert!(!u.can_undo() && !u.can_redo());
    }

    #[test]
    fn the_stack_keeps_the_latest_steps() {
        let mut u = UndoStack::default();
        for i in 0..(UNDO_LEN + 50) {
            u.record(&i);
        }
        let mut now = UNDO_LEN + 49;
        let mut n = 0;
        while let Some(b) = u.undo(&now) {
            now = b;
            n += 1;
        }
        assert_eq!(n, UNDO_LEN);
        assert_eq!(now, 49, "the oldest steps went first");
    }
}
