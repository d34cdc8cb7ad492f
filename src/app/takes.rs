//! The session's takes and character as files come and go: opening files into a session
//! (a file already in it is not added twice; adding takes to the corpus keeps the database and
//! the search, with a note that they were built without them), removing a take, and the hand
//! the data holds (a side the takes do not hold is refused with a message, never a silent wipe).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::app::character;
use crate::app::engine::{Data, LoadedTake, Opened};
use crate::app::session::{JobKind, Outcome, Session, Timeline};
use crate::layout::Side;
use crate::ops;

/// The path a file is known by in the session (canonical where it can be resolved).
fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Where the data holds the file `path`: "the test take", "the corpus" or "the character".
fn holder(data: &Data, path: &Path) -> Option<&'static str> {
    let is = |t: &LoadedTake| t.take.source.as_deref().is_some_and(|s| canonical(s) == path);
    if data.test.as_ref().is_some_and(is) {
        Some("the test take")
    } else if data.corpus.iter().any(is) {
        Some("in the corpus")
    } else if data.character.as_ref().and_then(|c| c.path.as_deref()).is_some_and(|c| canonical(c) == path) {
        Some("the character")
    } else {
        None
    }
}

/// The take whose markers name the roles (the first corpus take, else the test take).
fn roles_take(data: &Data) -> Option<&Arc<crate::take::Take>> {
    data.corpus.first().or(data.test.as_ref()).map(|t| &t.take)
}

/// The hands the data's markers can be worked on as: those its recognised layouts hold (a
/// ManipNet take whose file spells out no side is of either hand), both where nothing is
/// recognised (the roles are set by hand) or nothing is open.
pub fn data_sides(data: &Data) -> Vec<Side> {
    let Some(take) = roles_take(data) else { return vec![Side::Left, Side::Right] };
    let layouts = ops::corpus::named_layouts(take);
    if layouts.is_empty() || either_hand(take, &layouts) {
        return vec![Side::Left, Side::Right];
    }
    let mut v: Vec<Side> = layouts.iter().map(|l| l.side).collect();
    v.dedup();
    v
}

/// A layout whose names carry no side in a file that states none: the hand the user says
/// (as `handover handover --hand` takes it, [`ops::corpus::choose_layouts`]).
pub fn either_hand(take: &crate::take::Take, layouts: &[crate::layout::HandLayout]) -> bool {
    layouts.len() == 1 && layouts[0].preset == "manipnet" && ops::corpus::take_hand(take).is_none()
}

impl Session {
    /// Files opened (a pick, a drop, a recent file, the command line): each take or character
    /// once; takes added to a session keep its database and search (a note says to build
    /// again), a new test take or new markers start over.
    pub(crate) fn on_opened(&mut self, files: crate::app::session::OpenedFiles) {
        let fresh = self.data.demo;
        let mut data = if fresh { Data::default() } else { self.data.clone() };
        let mut takes: Vec<LoadedTake> = Vec::new();
        let mut new_character = None;
        for (path, r) in files {
            let known = canonical(&path);
            let held = holder(&data, &known).or_else(|| {
                let twice =
                    takes.iter().any(|t| t.take.source.as_deref().is_some_and(|s| canonical(s) == known));
                twice.then_some("opened twice")
            });
            match r {
                Ok(opened) => {
                    self.ui.remember(&path);
                    if let Some(held) = held {
                        self.info(format!(
                            "{} is already {held}: not added again (× in the takes table removes a take)",
                            crate::names::path(&path)
                        ));
                        continue;
                    }
                    match opened {
                        Opened::Take(t) => {
                            let units = crate::io::units::describe(t.take.units_read, &t.take.units_from);
                            self.info(format!("opened {}: {units}", t.name));
                            takes.push(t);
                        }
                        Opened::Character(c) => new_character = Some(c),
                    }
                }
                Err(e) => {
                    self.error(JobKind::Open, format!("cannot open {}: {e}", crate::names::path(&path)))
                }
            }
        }
        if takes.is_empty() && new_character.is_none() {
            return;
        }
        let added: Vec<String> = takes.iter().map(|t| t.name.clone()).collect();
        if !takes.is_empty() {
            let said = add_takes(&mut data, takes);
            self.info(said);
        }
        let character_changed = new_character.is_some();
        if let Some(c) = new_character {
            data.character = Some(c);
        }
        data.demo = false;
        self.auto_chain = false;
        let same = |a: Option<&LoadedTake>, b: Option<&LoadedTake>| match (a, b) {
            (Some(a), Some(b)) => Arc::ptr_eq(&a.take, &b.take),
            (None, None) => true,
            _ => false,
        };
        let keep = !fresh
            && same(data.test.as_ref(), self.data.test.as_ref())
            && same(
                data.corpus.first().or(data.test.as_ref()),
                self.data.corpus.first().or(self.data.test.as_ref()),
            );
        if !keep {
            self.ui.side = data.assign_roles(self.ui.side);
            self.set_data(data);
            return;
        }
        // the same test take and roles: what was built and searched stays
        self.data = data;
        if character_changed {
            self.load_character();
            self.start_fit();
        }
        if !added.is_empty() && self.db.is_some() {
            self.info(format!(
                "the database and the search are kept: they were built without {}; Build again to include it",
                added.join(", ")
            ));
        }
    }

    /// Reads the data's character for the view (the fit follows once it is read).
    pub(crate) fn load_character(&mut self) {
        self.character = None;
        self.fingers = None;
        self.jobs.discard(JobKind::Fit);
        match self.data.character.clone() {
            Some(c) => self.jobs.start(JobKind::Character, "character", move |_| {
                character::character_model(&c).map(Outcome::Character)
            }),
            None => self.jobs.discard(JobKind::Character),
        }
    }

    /// Removes corpus take `index`, or the test take (`None`), from the session. A corpus take
    /// leaves the database and the search as they are (a note says to build again) unless the
    /// markers that name the roles go with it; the test take takes its search, its
    /// reconstructions and its edits along, the database stays.
    pub(crate) fn remove_take(&mut self, index: Option<usize>) {
        let removed = match index {
            None => self.data.test.take(),
            Some(i) if i < self.data.corpus.len() => Some(self.data.corpus.remove(i)),
            Some(_) => None,
        };
        let Some(t) = removed else { return };
        if index.is_none() {
            let db = self.db.take();
            self.invalidate_db();
            self.db = db;
            self.editing = Default::default();
            self.timeline = Timeline::default();
            self.info(format!(
                "removed the test take {}: its search, reconstructions and edits went with it (the database stays; \"use as test\" picks another)",
                t.name
            ));
            return;
        }
        let markers = |d: &Data| roles_take(d).map(|t| t.markers.clone());
        let roles_from: Vec<String> = self.data.roles.iter().map(|(n, _)| n.clone()).collect();
        if markers(&self.data).is_none_or(|m| m != roles_from) {
            self.ui.side = self.data.assign_roles(self.ui.side);
            self.invalidate_db();
            self.info(format!(
                "removed {} from the corpus; the marker roles are those of the next take",
                t.name
            ));
        } else if self.db.is_some() {
            self.info(format!(
                "removed {} from the corpus; the database and the search were built with it: Build again without it",
                t.name
            ));
        } else {
            self.info(format!("removed {} from the corpus", t.name));
        }
    }
}

/// Adds takes opened together (`handover A.bvh B.bvh C.bvh`, one pick, one drop) to `data`:
/// while there is no test take and the data then holds two takes or more, the last one opened
/// is the test take and the others go to the corpus; otherwise all go to the corpus. Returns
/// the message that says which take is which.
pub(crate) fn add_takes(data: &mut Data, mut takes: Vec<LoadedTake>) -> String {
    let opened: Vec<String> = takes.iter().map(|t| t.name.clone()).collect();
    let test = if data.test.is_none() && data.corpus.len() + takes.len() >= 2 { takes.pop() } else { None };
    data.corpus.extend(takes);
    let corpus: Vec<&str> = data.corpus.iter().map(|t| t.name.as_str()).collect();
    let said = match (&test, &data.test) {
        (Some(t), _) => format!(
            "test take: {} (the last take opened); corpus: {} (\"use as test\" picks another)",
            t.name,
            corpus.join(", ")
        ),
        (None, Some(t)) => {
            format!("added to the corpus: {}; the test take stays {}", opened.join(", "), t.name)
        }
        (None, None) => format!("corpus: {}; open another take to test on", corpus.join(", ")),
    };
    if test.is_some() {
        data.test = test;
    }
    said
}
