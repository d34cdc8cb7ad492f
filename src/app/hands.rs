//! Both hands in one session: each hand present in the takes has its own work (roles,
//! database, search, picked set, reconstruction, edits, fitted fingers). The session's fields
//! hold the shown hand's (every panel and view reads them as before); the other hand's wait in
//! [`HandWork`], with their running jobs parked ([`crate::app::job_table::Parked`]): they go on,
//! and their results are applied to their own hand. The side selector swaps which one is shown
//! ([`Session::show_hand`]) and discards nothing; the export joins every hand's result into one
//! file ([`Session::export_hands`]).

use std::sync::Arc;

use crate::app::character::FingerAnimation;
use crate::app::commands::Role;
use crate::app::edits_ui::Editing;
use crate::app::engine::{HandResult, PoseDatabase, Reconstruction, SearchResult};
use crate::app::job_table::{JobKind, Parked};
use crate::app::session::{Custom, Session};
use crate::layout::{Place, Side};

/// One hand's work while the other hand is shown.
pub struct HandWork {
    pub side: Side,
    /// Its marker roles, layout places and preset ([`crate::app::engine::Data`]'s while shown).
    pub roles: Vec<(String, Role)>,
    pub places: Vec<(String, Place)>,
    pub preset: Option<String>,
    pub db: Option<Arc<PoseDatabase>>,
    pub search: Option<SearchResult>,
    /// Its ranked table is of an earlier database ([`Session::search_stale`] while shown).
    pub search_stale: bool,
    pub selected_row: Option<usize>,
    pub recon: Option<Reconstruction>,
    pub custom: Custom,
    pub editing: Editing,
    pub fingers: Option<Arc<FingerAnimation>>,
    /// Its jobs still running ([`JobKind::PER_HAND`]).
    pub(crate) jobs: Vec<Parked>,
}

impl HandWork {
    /// The result it exports and fits: the picked set's, else the selected row's.
    pub fn shown(&self) -> Option<&Reconstruction> {
        self.custom.result.as_ref().or(self.recon.as_ref())
    }

    /// Whether any of its jobs still runs.
    pub fn busy(&self) -> bool {
        !self.jobs.is_empty()
    }

    /// Drops what depends on the corpus and the test take (kept: the roles and the picks).
    fn invalidate(&mut self) {
        let picks = std::mem::take(&mut self.custom.picks);
        *self = HandWork {
            side: self.side,
            roles: std::mem::take(&mut self.roles),
            places: std::mem::take(&mut self.places),
            preset: self.preset.take(),
            custom: Custom { picks, result: None },
            editing: std::mem::take(&mut self.editing),
            ..HandWork::empty(self.side)
        };
    }

    fn empty(side: Side) -> HandWork {
        HandWork {
            side,
            roles: Vec::new(),
            places: Vec::new(),
            preset: None,
            db: None,
            search: None,
            search_stale: false,
            selected_row: None,
            recon: None,
            custom: Custom::default(),
            editing: Editing::default(),
            fingers: None,
            jobs: Vec::new(),
        }
    }
}

/// A hand's state in one line: "db p = 100 · set THM3, IDX3, PNK3 (2.1 mm)", "no db".
fn status_line(db: Option<&PoseDatabase>, shown: Option<&Reconstruction>, busy: bool) -> String {
    let mut s = match db {
        Some(db) => format!("db p = {}", db.info.p),
        None => "no db".to_string(),
    };
    if let Some(r) = shown {
        s.push_str(&format!(" · set {} ({:.1} mm)", r.set.join(", "), r.mean_mm));
    }
    if busy {
        s.push_str(" · working…");
    }
    s
}

impl Session {
    /// The hands the first take's recognised layouts name, left first.
    pub fn named_sides(&self) -> Vec<Side> {
        let Some(first) = self.data.corpus.first().or(self.data.test.as_ref()) else { return Vec::new() };
        let layouts = crate::ops::corpus::named_layouts(&first.take);
        [Side::Left, Side::Right].into_iter().filter(|s| layouts.iter().any(|l| l.side == *s)).collect()
    }

    /// The hands that can be selected ([`crate::app::takes::data_sides`]): those the takes'
    /// layouts hold; both where none is recognised (the side is then only the label of the
    /// roles picked by hand) or a ManipNet take's file spells out no side.
    pub fn sides_present(&self) -> Vec<Side> {
        crate::app::takes::data_sides(&self.data)
    }

    /// The work of `side` while another hand is shown.
    pub fn other_hand(&self, side: Side) -> Option<&HandWork> {
        self.other_hands.iter().find(|h| h.side == side)
    }

    /// `side`'s state in one line for the hand selector (and the switch's message).
    pub fn hand_status(&self, side: Side) -> String {
        if side == self.ui.side {
            let busy = JobKind::PER_HAND.iter().any(|&k| self.jobs.running(k));
            let shown = self.custom.result.as_ref().or(self.recon.as_ref());
            return status_line(self.db.as_deref(), shown, busy);
        }
        match self.other_hand(side) {
            Some(h) => status_line(h.db.as_deref(), h.shown(), h.busy()),
            None => "no db".to_string(),
        }
    }

    /// Shows `side`'s work ([`crate::app::commands::Command::SetSide`]): the shown hand's
    /// work, its running jobs included, is kept aside; `side`'s comes back as it was left (or
    /// starts from the roles its layout gives). A hand the takes lack is refused.
    pub fn show_hand(&mut self, side: Side) {
        if side == self.ui.side {
            return;
        }
        if !self.sides_present().contains(&side) {
            let held: Vec<String> = self.sides_present().iter().map(ToString::to_string).collect();
            let take =
                self.data.corpus.first().or(self.data.test.as_ref()).map_or("the takes", |t| t.name.as_str());
            self.error(
                JobKind::Open,
                format!(
                    "hand: the takes hold no {side} hand ({take} holds only the {} hand); the side stays {} and nothing was cleared",
                    held.join(" and "),
                    self.ui.side
                ),
            );
            return;
        }
        self.swap_hand(side);
        // the ranked table starts again at its top
        self.search_serial += 1;
        self.info(format!("showing the {side} hand: {}", self.hand_status(side)));
        self.frame_camera();
        self.frame_character_camera(false);
    }

    /// Puts the shown hand's work aside and `side`'s in its place, without a word.
    fn swap_hand(&mut self, side: Side) {
        let shown = self.take_shown_hand();
        self.other_hands.push(shown);
        match self.other_hands.iter().position(|h| h.side == side) {
            Some(i) => {
                let h = self.other_hands.remove(i);
                self.put_shown_hand(h);
            }
            None => self.ui.side = self.data.assign_roles(side),
        }
    }

    /// Moves the shown hand's work out of the session (its jobs parked).
    fn take_shown_hand(&mut self) -> HandWork {
        let jobs = JobKind::PER_HAND.iter().filter_map(|&k| self.jobs.park(k)).collect();
        HandWork {
            side: self.ui.side,
            roles: std::mem::take(&mut self.data.roles),
            places: std::mem::take(&mut self.data.places),
            preset: self.data.preset.take(),
            db: self.db.take(),
            search: self.search.take(),
            search_stale: std::mem::take(&mut self.search_stale),
            selected_row: self.selected_row.take(),
            recon: self.recon.take(),
            custom: std::mem::take(&mut self.custom),
            editing: std::mem::take(&mut self.editing),
            fingers: self.fingers.take(),
            jobs,
        }
    }

    fn put_shown_hand(&mut self, h: HandWork) {
        self.ui.side = h.side;
        self.data.roles = h.roles;
        self.data.places = h.places;
        self.data.preset = h.preset;
        self.db = h.db;
        self.search = h.search;
        self.search_stale = h.search_stale;
        self.selected_row = h.selected_row;
        self.recon = h.recon;
        self.custom = h.custom;
        self.editing = h.editing;
        self.fingers = h.fingers;
        for j in h.jobs {
            self.jobs.unpark(j);
        }
    }

    /// Forgets the other hands' work (new data).
    pub(crate) fn drop_other_hands(&mut self) {
        self.other_hands.clear();
    }

    /// Drops the other hands' results that depend on the corpus and the test take (the test
    /// take changed); their roles and picks stay.
    pub(crate) fn invalidate_other_hands(&mut self) {
        for h in &mut self.other_hands {
            h.invalidate();
        }
    }

    /// Whether a job of a hand not shown still runs.
    pub fn other_hands_busy(&self) -> bool {
        self.other_hands.iter().any(HandWork::busy)
    }

    /// Applies the finished jobs of the hands not shown (`wait`: waits for each, tests), each
    /// to its own hand; the messages they give name the hand.
    pub(crate) fn poll_other_hands(&mut self, wait: bool) {
        for _ in 0..64 {
            let found = self.other_hands.iter_mut().find_map(|h| {
                if wait && !h.jobs.is_empty() {
                    let j = h.jobs.remove(0);
                    return Some((h.side, j.kind(), j.wait()));
                }
                let (k, r) = h.jobs.iter_mut().enumerate().find_map(|(k, j)| j.poll().map(|r| (k, r)))?;
                Some((h.side, h.jobs.remove(k).kind(), r))
            });
            let Some((side, kind, r)) = found else { return };
            let shown = self.ui.side;
            let said = self.said;
            self.swap_hand(side);
            self.on_result(kind, r);
            self.swap_hand(shown);
            self.name_hand_in_messages(said, side);
        }
    }

    /// Prefixes the messages said since [`Session::said`] was `from` with "`side` hand: ".
    fn name_hand_in_messages(&mut self, from: usize, side: Side) {
        let n = self.said.saturating_sub(from);
        let prefix = format!("{side} hand: ");
        for m in self.log.iter_mut().rev().take(n) {
            m.text.insert_str(0, &prefix);
        }
        for m in self.messages.iter_mut().rev().take(n) {
            m.text.insert_str(0, &prefix);
        }
    }

    /// Every hand's result to export, left first: its shown reconstruction (edits applied)
    /// and its database; and the hands the takes name that have none.
    pub fn export_hands(&self) -> (Vec<HandResult>, Vec<Side>) {
        let shown = self.custom.result.as_ref().or(self.recon.as_ref()).map(|r| (self.ui.side, r, &self.db));
        let others = self.other_hands.iter().filter_map(|h| h.shown().map(|r| (h.side, r, &h.db)));
        let mut done: Vec<HandResult> = shown
            .into_iter()
            .chain(others)
            .map(|(side, r, db)| HandResult { side, recon: r.clone(), db: db.clone() })
            .collect();
        done.sort_by_key(|h| h.side != Side::Left);
        let missing = self.named_sides().into_iter().filter(|s| !done.iter().any(|h| h.side == *s)).collect();
        (done, missing)
    }
}
