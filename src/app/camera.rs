//! Camera moves every 3D view shares: zoom towards the cursor by a bounded step per wheel notch
//! with a near limit (the eye stays outside what the view frames), framing a sphere, the reset view, and the markers that
//! make the hand in use (what "frame hand" and "follow" look at).

use glam::{Vec2, Vec3};

use crate::app::commands::Role;
use crate::layout::Side;
use crate::render::OrbitCamera;
use crate::take::Take;

/// How far one scroll-wheel notch zooms: 8 % nearer (or farther), so six notches come a little
/// over 1.5 times nearer, not into the hand.
pub const ZOOM_PER_NOTCH: f32 = 1.08;

/// The zoom factor (> 1 nearer) of a scroll of `scroll_points`, where one wheel notch scrolls
/// `notch_points` (egui's `line_scroll_speed`); a touchpad's points zoom in proportion.
pub fn zoom_factor(scroll_points: f32, notch_points: f32) -> f32 {
    if !(scroll_points.is_finite() && notch_points > 0.0) {
        return 1.0;
    }
    ZOOM_PER_NOTCH.powf(scroll_points / notch_points)
}

/// How far outside the framed sphere the eye stays, as a share of its radius.
pub const NEAR_MARGIN: f32 = 0.5;

/// The nearest the eye may come to the target, for a view framing a sphere of `radius_mm`:
/// half a radius outside its surface, so zooming in stops outside the hand instead of inside
/// it (or inside the character's forearm).
pub fn near_limit_mm(radius_mm: f32) -> f32 {
    radius_mm.max(5.0) * (1.0 + NEAR_MARGIN)
}

/// Zooms by `factor` (> 1 closer) towards the point under the cursor at `ndc` (-1..1, y up)
/// of a view of `aspect`: that point of the target's depth plane stays under the cursor. The
/// distance stays at or beyond `near_mm`; a clamped zoom moves the target only as far as the
/// distance changed.
pub fn zoom_at(cam: &mut OrbitCamera, factor: f32, ndc: Vec2, aspect: f32, near_mm: f32) {
    if !(factor.is_finite() && factor > 0.0) {
        return;
    }
    let d0 = cam.distance_mm;
    let d1 = (d0 / factor).clamp(near_mm.min(d0), 100_000.0);
    if d1 == d0 {
        return;
    }
    // the point under the cursor on the plane through the target, facing the camera
    let (o, dir) = cam.ray(ndc, aspect);
    let fwd = (cam.target() - cam.eye()).normalize_or_zero();
    let denom = dir.dot(fwd);
    let under = if denom > 1e-6 { o + dir * ((cam.target() - o).dot(fwd) / denom) } else { cam.target() };
    // scaling the distance by s about the eye's direction scales the view plane's extent by s:
    // moving the target by (1 - s) of its offset to `under` keeps `under` where it was
    let s = d1 / d0;
    let t = cam.target() + (under - cam.target()) * (1.0 - s);
    cam.target_mm = t.to_array();
    cam.distance_mm = d1;
}

/// Looks at a sphere around `center` so it fills the view, keeping the orientation; the
/// distance respects the near limit.
pub fn frame(cam: &mut OrbitCamera, center: Vec3, radius_mm: f32) {
    cam.frame(center, radius_mm);
    cam.distance_mm = cam.distance_mm.max(near_limit_mm(radius_mm));
}

/// The orientation a reset restores for the marker views.
pub fn reset_orientation(cam: &mut OrbitCamera) {
    let d = OrbitCamera::default();
    (cam.yaw, cam.pitch, cam.fov_y) = (d.yaw, d.pitch, d.fov_y);
}

/// A yaw that looks at a hand at `hand` from the front (glTF's +Z) and from outside the body
/// (away from `body`): the body is never between the eye and the hand.
pub fn outside_yaw(hand: Vec3, body: Vec3) -> f32 {
    let out = Vec3::new(hand.x - body.x, 0.0, hand.z - body.z).normalize_or_zero();
    let dir = Vec3::Z + out;
    dir.x.atan2(dir.z)
}

/// Whether `cam` looks at a hand at `hand` from the side of the body centred at `body` (its
/// eye on the body's side of the hand, so the torso or a thigh may hide the hand): framing the
/// hand then turns the view to [`outside_yaw`].
pub fn looks_from_the_body(cam: &OrbitCamera, hand: Vec3, body: Vec3) -> bool {
    let out = Vec3::new(hand.x - body.x, 0.0, hand.z - body.z).normalize_or_zero();
    let eye = cam.eye() - cam.target();
    Vec3::new(eye.x, 0.0, eye.z).normalize_or_zero().dot(out) < 0.0
}

/// Which markers of `take` make the hand drawn and framed: in use (alignment or candidate) and
/// on the other hand (named for the other side by a recognised layout, when the take holds
/// both hands). Without roles every marker is in use.
pub fn hand_markers(take: &Take, roles: &[(String, Role)], side: Side) -> (Vec<bool>, Vec<bool>) {
    let role = |n: &str| roles.iter().find(|(m, _)| m == n).map(|r| r.1);
    let other: Vec<String> = crate::layout::detect(&take.markers)
        .into_iter()
        .filter(|l| l.side != side)
        .flat_map(|l| l.align.into_iter().chain(l.candidates))
        .collect();
    let is_other: Vec<bool> = take.markers.iter().map(|n| other.contains(n)).collect();
    let any_role = roles.iter().any(|(_, r)| *r != Role::Ignored);
    let in_use: Vec<bool> = take
        .markers
        .iter()
        .zip(&is_other)
        .map(|(n, o)| if any_role { matches!(role(n), Some(Role::Alignment | Role::Candidate)) } else { !o })
        .collect();
    (in_use, is_other)
}

/// Centre and radius (mm) of the markers `keep` selects at frame `f`; `None` when none is
/// there.
pub fn marker_bounds(take: &Take, f: usize, keep: &[bool]) -> Option<(Vec3, f32)> {
    let pts: Vec<Vec3> = (0..take.n_markers())
        .filter(|&m| keep.get(m).copied().unwrap_or(true))
        .filter_map(|m| take.get(f, m))
        .collect();
    bounds_of(&pts)
}

/// Centre and radius of points' bounding box (at least 1 mm).
pub fn bounds_of(pts: &[Vec3]) -> Option<(Vec3, f32)> {
    if pts.is_empty() {
        return None;
    }
    let lo = pts.iter().fold(Vec3::splat(f32::INFINITY), |a, b| a.min(*b));
    let hi = pts.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, b| a.max(*b));
    Some(((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zooming_at_the_cursor_keeps_the_point_under_it() {
        let mut cam = OrbitCamera::default();
        cam.frame(Vec3::new(10.0, 20.0, 30.0), 100.0);
        let aspect = 1.6;
        let ndc = Vec2::new(0.5, -0.3);
        // the target-plane point under the cursor
        let (o, d) = cam.ray(ndc, aspect);
        let fwd = (cam.target() - cam.eye()).normalize();
        let p = o + d * ((cam.target() - o).dot(fwd) / d.dot(fwd));
        let d0 = cam.distance_mm;
        zoom_at(&mut cam, 2.0, ndc, aspect, 1.0);
        assert!((cam.distance_mm - d0 / 2.0).abs() < 1e-3);
        let back = cam.project(p, aspect).unwrap();
        assert!((back - ndc).length() < 1e-4, "{back} vs {ndc}");
        // at the centre it is a plain zoom: the target stays
        let t = cam.target();
        zoom_at(&mut cam, 1.5, Vec2::ZERO, aspect, 1.0);
        assert!((cam.target() - t).length() < 1e-3);
    }

    #[test]
    fn zoom_stops_at_the_near_limit_and_framing_respects_it() {
        let mut cam = OrbitCamera::default();
        frame(&mut cam, Vec3::ZERO, 100.0);
        let framed = cam.distance_mm;
        assert!(framed > near_limit_mm(100.0));
        for _ in 0..40 {
            zoom_at(&mut cam, 1.3, Vec2::new(0.2, 0.1), 1.0, near_limit_mm(100.0));
        }
        assert_eq!(cam.distance_mm, 150.0, "never inside the framed sphere nor at its surface");
        // zooming out is not limited by it
        zoom_at(&mut cam, 0.5, Vec2::ZERO, 1.0, near_limit_mm(100.0));
        assert_eq!(cam.distance_mm, 300.0);
        // a camera already nearer than the limit is not pushed out by a zoom in
        cam.distance_mm = 50.0;
        zoom_at(&mut cam, 2.0, Vec2::ZERO, 1.0, 100.0);
        assert_eq!(cam.distance_mm, 50.0);
        // framing brings it back out
        frame(&mut cam, Vec3::ZERO, 100.0);
        assert_eq!(cam.distance_mm, framed);
        assert_eq!(cam.target(), Vec3::ZERO);
    }

    #[test]
    fn a_wheel_notch_zooms_at_most_a_tenth_and_six_stay_outside_the_hand() {
        // egui's wheel notch is 40 points on native
        let notch = 40.0;
        let one = zoom_factor(notch, notch);
        assert!(one > 1.0 && one <= 1.1, "{one}");
        assert!((zoom_factor(-notch, notch) * one - 1.0).abs() < 1e-6, "out undoes in");
        // a notch spread by egui over frames zooms as much as one step
        let spread: f32 = (0..5).map(|_| zoom_factor(notch / 5.0, notch)).product();
        assert!((spread - one).abs() < 1e-5, "{spread} vs {one}");
        assert_eq!(zoom_factor(f32::NAN, notch), 1.0);
        assert_eq!(zoom_factor(notch, 0.0), 1.0);
        // six notches from a framed view leave the eye outside the hand's sphere
        let mut cam = OrbitCamera::default();
        frame(&mut cam, Vec3::ZERO, 80.0);
        let framed = cam.distance_mm;
        for _ in 0..6 {
            zoom_at(&mut cam, zoom_factor(notch, notch), Vec2::new(0.3, 0.2), 1.5, near_limit_mm(80.0));
        }
        assert!(cam.distance_mm >= framed / 1.1f32.powi(6) - 1e-3, "{} from {framed}", cam.distance_mm);
        assert!(cam.distance_mm >= 80.0 * 1.5 - 1e-3, "{}", cam.distance_mm);
    }

    #[test]
    fn the_reset_yaw_looks_from_the_front_and_outside_the_body() {
        // a right hand of a character facing +Z sits at -X
        let yaw = outside_yaw(Vec3::new(-600.0, 900.0, 0.0), Vec3::new(0.0, 1000.0, 0.0));
        let cam = OrbitCamera { yaw, pitch: 0.0, ..Default::default() };
        let eye_dir = (cam.eye() - cam.target()).normalize();
        assert!(eye_dir.x < -0.5 && eye_dir.z > 0.5, "{eye_dir}");
        let (hand, body) = (Vec3::new(600.0, 900.0, 0.0), Vec3::new(0.0, 1000.0, 0.0));
        let yaw = outside_yaw(hand, body);
        let cam = OrbitCamera { yaw, pitch: 0.0, ..Default::default() };
        let eye_dir = (cam.eye() - cam.target()).normalize();
        assert!(eye_dir.x > 0.5 && eye_dir.z > 0.5, "{eye_dir}");
        assert!(!looks_from_the_body(&cam, hand, body));
        // from the other side of the hand the body is in the way
        let behind = OrbitCamera { yaw: yaw + std::f32::consts::PI, pitch: 0.3, ..Default::default() };
        assert!(looks_from_the_body(&behind, hand, body));
    }

    #[test]
    fn the_hand_in_use_leaves_out_the_other_hand_and_ignored_markers() {
        let mut names: Vec<String> = Vec::new();
        for side in ["L-", "R-"] {
            names.extend(["Wan-1", "Wan-2", "Wan-nei", "Wan-wai"].iter().map(|k| format!("{side}{k}")));
            for f in ['A', 'B', 'C', 'D', 'E'] {
                names.extend((1..=3).map(|n| format!("{side}{f}{n}")));
            }
        }
        names.push("Marker1".into());
        let n = names.len();
        let frame: Vec<Option<Vec3>> = (0..n)
            .map(|i| match i {
                _ if i == n - 1 => Some(Vec3::new(-500.0, 0.0, 0.0)),
                _ if i >= 19 => Some(Vec3::new(900.0, 0.0, 0.0)),
                1 => None,
                _ => Some(Vec3::new(i as f32 * 5.0, 0.0, 0.0)),
            })
            .collect();
        let take = Take::from_mm(names.clone(), 120.0, vec![frame]).unwrap();
        // no roles yet: every marker but the other hand's
        let (in_use, other) = hand_markers(&take, &[], Side::Left);
        assert_eq!(other, (0..n).map(|i| (19..38).contains(&i)).collect::<Vec<_>>());
        assert_eq!(in_use, other.iter().map(|o| !o).collect::<Vec<_>>());
        // with roles: the alignment and candidate markers
        let roles: Vec<(String, Role)> = names
            .iter()
            .enumerate()
            .map(|(i, m)| (m.clone(), if i < 19 { Role::Candidate } else { Role::Ignored }))
            .collect();
        let (in_use, _) = hand_markers(&take, &roles, Side::Left);
        assert_eq!(in_use, (0..n).map(|i| i < 19).collect::<Vec<_>>());
        // their bounds leave out the other hand (x = 900) and the object marker (x = -500)
        let (c, r) = marker_bounds(&take, 0, &in_use).unwrap();
        assert_eq!((c, r), (Vec3::new(45.0, 0.0, 0.0), 45.0));
    }
}
