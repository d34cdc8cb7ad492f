//! Pure CPU draw lists for the 3D views (marker spheres, bone segments, ground grid) and the
//! orbit camera with ray picking: everything here is unit-testable without a GPU.

use glam::{Mat4, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::layout::Place;
use crate::take::Take;

/// One marker sphere, drawn as a screen-facing impostor. Positions in mm, project axes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SphereInstance {
    pub center_mm: [f32; 3],
    pub radius_mm: f32,
    /// Linear-ish RGBA in 0..1 (written as is into a non-sRGB target).
    pub color: [f32; 4],
}

/// One end of a line segment (bones, grid).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    pub pos_mm: [f32; 3],
    pub color: [f32; 4],
}

/// Everything one 3D view draws in one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DrawList {
    pub spheres: Vec<SphereInstance>,
    /// Pairs of vertices (line list).
    pub lines: Vec<LineVertex>,
}

/// Colours used by the views (RGBA 0..1).
pub mod palette {
    pub const BACKGROUND: [f32; 4] = [0.11, 0.12, 0.14, 1.0];
    pub const GRID: [f32; 4] = [0.28, 0.30, 0.34, 1.0];
    pub const GRID_AXIS: [f32; 4] = [0.45, 0.47, 0.52, 1.0];
    pub const TRUTH: [f32; 4] = [0.35, 0.70, 1.00, 1.0];
    pub const SYNTH: [f32; 4] = [1.00, 0.62, 0.25, 1.0];
    pub const ALIGN: [f32; 4] = [0.65, 0.65, 0.70, 1.0];
    pub const PICKED: [f32; 4] = [0.20, 1.00, 0.40, 1.0];
    pub const HOVER: [f32; 4] = [1.00, 1.00, 1.00, 1.0];
    pub const BONE: [f32; 4] = [0.80, 0.82, 0.86, 1.0];
    pub const IGNORED: [f32; 4] = [0.40, 0.40, 0.42, 1.0];
}

impl DrawList {
    pub fn is_empty(&self) -> bool {
        self.spheres.is_empty() && self.lines.is_empty()
    }

    pub fn sphere(&mut self, center_mm: Vec3, radius_mm: f32, color: [f32; 4]) {
        self.spheres.push(SphereInstance { center_mm: center_mm.to_array(), radius_mm, color });
    }

    pub fn line(&mut self, a: Vec3, b: Vec3, color: [f32; 4]) {
        self.lines.push(LineVertex { pos_mm: a.to_array(), color });
        self.lines.push(LineVertex { pos_mm: b.to_array(), color });
    }

    /// A square ground grid on the plane `y = y_mm`, centred under `center`, `lines` lines a side.
    pub fn grid(&mut self, center: Vec3, y_mm: f32, step_mm: f32, lines: u32) {
        let half = (lines / 2) as i32;
        let ext = half as f32 * step_mm;
        let (cx, cz) = ((center.x / step_mm).round() * step_mm, (center.z / step_mm).round() * step_mm);
        for i in -half..=half {
            let o = i as f32 * step_mm;
            let c = if i == 0 { palette::GRID_AXIS } else { palette::GRID };
            self.line(Vec3::new(cx + o, y_mm, cz - ext), Vec3::new(cx + o, y_mm, cz + ext), c);
            self.line(Vec3::new(cx - ext, y_mm, cz + o), Vec3::new(cx + ext, y_mm, cz + o), c);
        }
    }

    /// Marker spheres of frame `f` of `take`; `style(m)` gives colour and radius, `None` hides
    /// the marker. Missing samples are not drawn.
    pub fn markers(&mut self, take: &Take, f: usize, style: impl Fn(usize) -> Option<([f32; 4], f32)>) {
        if f >= take.n_frames() {
            return;
        }
        for m in 0..take.n_markers() {
            if let (Some(p), Some((color, r))) = (take.get(f, m), style(m)) {
                self.sphere(p, r, color);
            }
        }
    }

    /// Bone segments between marker pairs at frame `f` (skipped where either end is missing).
    pub fn bones(&mut self, take: &Take, f: usize, bones: &[(usize, usize)], color: [f32; 4]) {
        if f >= take.n_frames() {
            return;
        }
        for &(a, b) in bones {
            if a >= take.n_markers() || b >= take.n_markers() {
                continue;
            }
            if let (Some(pa), Some(pb)) = (take.get(f, a), take.get(f, b)) {
                self.line(pa, pb, color);
            }
        }
    }
}

/// Bone segments for a marker take from where markers sit on the hand: each finger's markers
/// are chained by joint (base to tip), and the base joint connects to the nearest
/// wrist/dorsum marker in name order (the first such marker found). Indices into `markers`.
pub fn bones_from_places(markers: &[String], places: &[(String, Place)]) -> Vec<(usize, usize)> {
    use crate::layout::Finger;
    let idx = |n: &str| markers.iter().position(|m| m == n);
    let mut root = None;
    let mut dorsum = Vec::new();
    for (name, place) in places {
        if let (Some(i), Place::Dorsum | Place::Wrist) = (idx(name), place) {
            if matches!(place, Place::Dorsum) || root.is_none() {
                root = root.or(Some(i));
            }
            dorsum.push(i);
        }
    }
    let mut out = Vec::new();
    // the palm: connect the hand's dorsum/wrist markers in order
    for w in dorsum.windows(2) {
        out.push((w[0], w[1]));
    }
    for finger in [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky] {
        let mut chain: Vec<(u8, usize)> = places
            .iter()
            .filter_map(|(n, p)| match p {
                Place::Finger { finger: f, joint } if *f == finger => idx(n).map(|i| (*joint, i)),
                _ => None,
            })
            .collect();
        chain.sort();
        if let (Some(r), Some(&(_, first))) = (root, chain.first()) {
            out.push((r, first));
        }
        for w in chain.windows(2) {
            out.push((w[0].1, w[1].1));
        }
    }
    out
}

/// Green (0) → yellow → red (`max_mm` and above) for error-coloured markers.
pub fn error_color(err_mm: f32, max_mm: f32) -> [f32; 4] {
    let t = if max_mm > 0.0 && err_mm.is_finite() { (err_mm / max_mm).clamp(0.0, 1.0) } else { 0.0 };
    if t < 0.5 { [2.0 * t, 0.85, 0.2, 1.0] } else { [1.0, 0.85 * (2.0 - 2.0 * t), 0.2, 1.0] }
}

/// Centre and radius (mm) of all present samples of a take; `None` for a take with none.
pub fn bounds(take: &Take) -> Option<(Vec3, f32)> {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut any = false;
    for (p, ok) in take.positions_mm().iter().zip(take.present_mask()) {
        if *ok {
            let v = Vec3::from_array(*p);
            lo = lo.min(v);
            hi = hi.max(v);
            any = true;
        }
    }
    any.then(|| ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1.0)))
}

/// Centre and radius (mm) of one frame's present markers.
pub fn frame_bounds(take: &Take, f: usize) -> Option<(Vec3, f32)> {
    if f >= take.n_frames() {
        return None;
    }
    let pts: Vec<Vec3> = (0..take.n_markers()).filter_map(|m| take.get(f, m)).collect();
    if pts.is_empty() {
        return None;
    }
    let lo = pts.iter().fold(Vec3::splat(f32::INFINITY), |a, b| a.min(*b));
    let hi = pts.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, b| a.max(*b));
    Some(((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1.0)))
}

/// An orbit camera around a target, shared by the side-by-side views. Lengths in mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    pub target_mm: [f32; 3],
    /// Rotation about +Y, radians.
    pub yaw: f32,
    /// Elevation, radians, kept inside (-89°, 89°).
    pub pitch: f32,
    pub distance_mm: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        OrbitCamera { target_mm: [0.0; 3], yaw: 0.6, pitch: 0.45, distance_mm: 400.0, fov_y: 0.7 }
    }
}

impl OrbitCamera {
    pub fn target(&self) -> Vec3 {
        Vec3::from_array(self.target_mm)
    }

    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target() + Vec3::new(cp * sy, sp, cp * cy) * self.distance_mm
    }

    pub fn view(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target(), Vec3::Y)
    }

    pub fn near_far(&self) -> (f32, f32) {
        ((self.distance_mm * 0.01).max(0.1), self.distance_mm * 20.0 + 10_000.0)
    }

    /// wgpu clip space (y up, z in 0..1).
    pub fn proj(&self, aspect: f32) -> Mat4 {
        let (n, f) = self.near_far();
        glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), n, f)
    }

    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        self.proj(aspect) * self.view()
    }

    /// Rotate by a drag of `(dx, dy)` radians.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx;
        self.pitch = (self.pitch + dy).clamp(-1.55, 1.55);
    }

    /// Move the target in the view plane by a drag of `delta` points in a view `height_pt` tall.
    pub fn pan(&mut self, delta: Vec2, height_pt: f32) {
        let v = self.view();
        let right = Vec3::new(v.x_axis.x, v.y_axis.x, v.z_axis.x);
        let up = Vec3::new(v.x_axis.y, v.y_axis.y, v.z_axis.y);
        let mm_per_pt = 2.0 * self.distance_mm * (self.fov_y * 0.5).tan() / height_pt.max(1.0);
        let t = self.target() + (-right * delta.x + up * delta.y) * mm_per_pt;
        self.target_mm = t.to_array();
    }

    /// Zoom by a factor (> 1 moves closer).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance_mm = (self.distance_mm / factor).clamp(10.0, 100_000.0);
        }
    }

    /// Look at a sphere of `radius_mm` around `center` so that it fills the view.
    pub fn frame(&mut self, center: Vec3, radius_mm: f32) {
        self.target_mm = center.to_array();
        self.distance_mm = (radius_mm / (self.fov_y * 0.5).sin() * 1.4).clamp(10.0, 100_000.0);
    }

    /// The ray through a point of the view given in normalised coordinates
    /// (`-1..1`, x right, y up): origin at the eye, unit direction.
    pub fn ray(&self, ndc: Vec2, aspect: f32) -> (Vec3, Vec3) {
        let inv = self.view_proj(aspect).inverse();
        let near = inv.project_point3(ndc.extend(0.0));
        let far = inv.project_point3(ndc.extend(1.0));
        (self.eye(), (far - near).normalize_or_zero())
    }

    /// Where a world point lands in normalised view coordinates (`None` behind the camera).
    pub fn project(&self, p: Vec3, aspect: f32) -> Option<Vec2> {
        let c = self.view_proj(aspect) * p.extend(1.0);
        (c.w > 1e-6).then(|| Vec2::new(c.x / c.w, c.y / c.w))
    }
}

/// The candidate nearest the ray's origin among those the ray passes within `radius_mm` of.
/// `points` are `(id, position)`; returns the id.
pub fn pick(points: &[(usize, Vec3)], origin: Vec3, dir: Vec3, radius_mm: f32) -> Option<usize> {
    let mut best: Option<(f32, usize)> = None;
    for &(id, p) in points {
        let t = (p - origin).dot(dir);
        if t <= 0.0 {
            continue;
        }
        let d = (origin + dir * t - p).length();
        if d <= radius_mm && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, id));
        }
    }
    best.map(|(_, id)| id)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::Finger;

    fn take() -> Take {
        let names = vec!["W".to_string(), "I1".to_string(), "I2".to_string()];
        let frames = vec![
            vec![Some(Vec3::ZERO), Some(Vec3::new(10.0, 0.0, 0.0)), None],
            vec![Some(Vec3::ZERO), Some(Vec3::new(10.0, 0.0, 0.0)), Some(Vec3::new(20.0, 0.0, 0.0))],
        ];
        Take::from_mm(names, 120.0, frames).unwrap()
    }

    #[test]
    fn missing_markers_and_bones_are_not_drawn() {
        let t = take();
        let mut dl = DrawList::default();
        dl.markers(&t, 0, |_| Some((palette::TRUTH, 5.0)));
        assert_eq!(dl.spheres.len(), 2);
        dl.bones(&t, 0, &[(0, 1), (1, 2)], palette::BONE);
        assert_eq!(dl.lines.len(), 2, "the bone to the missing marker must be skipped");
        let mut dl2 = DrawList::default();
        dl2.markers(&t, 1, |m| (m != 0).then_some((palette::SYNTH, 4.0)));
        assert_eq!(dl2.spheres.len(), 2);
        assert_eq!(dl2.spheres[1].center_mm, [20.0, 0.0, 0.0]);
        assert_eq!(dl2.spheres[1].radius_mm, 4.0);
        let mut dl3 = DrawList::default();
        dl3.markers(&t, 99, |_| Some((palette::SYNTH, 4.0)));
        assert!(dl3.is_empty());
    }

    #[test]
    fn grid_has_two_lines_per_step() {
        let mut dl = DrawList::default();
        dl.grid(Vec3::ZERO, -5.0, 50.0, 10);
        assert_eq!(dl.lines.len(), 2 * 2 * 11);
        assert!(dl.lines.iter().all(|v| v.pos_mm[1] == -5.0));
    }

    #[test]
    fn bones_follow_fingers_from_the_dorsum() {
        let names: Vec<String> = ["D", "I_tip", "I_base", "T0"].iter().map(|s| s.to_string()).collect();
        let places = vec![
            ("D".to_string(), Place::Dorsum),
            ("I_tip".to_string(), Place::Finger { finger: Finger::Index, joint: 3 }),
            ("I_base".to_string(), Place::Finger { finger: Finger::Index, joint: 0 }),
            ("T0".to_string(), Place::Finger { finger: Finger::Thumb, joint: 0 }),
        ];
        let b = bones_from_places(&names, &places);
        assert!(b.contains(&(0, 3)), "thumb base to dorsum: {b:?}");
        assert!(b.contains(&(0, 2)), "index base to dorsum: {b:?}");
        assert!(b.contains(&(2, 1)), "index base to tip: {b:?}");
        assert!(!b.contains(&(0, 1)), "the tip is not tied to the dorsum: {b:?}");
        assert_eq!(b.len(), 3);
    }

    #[test]
    fn camera_projects_its_target_to_the_centre_and_rays_hit_it() {
        let mut cam = OrbitCamera::default();
        cam.frame(Vec3::new(100.0, 50.0, -20.0), 80.0);
        let c = cam.project(cam.target(), 1.5).unwrap();
        assert!(c.length() < 1e-4, "{c}");
        let (o, d) = cam.ray(Vec2::ZERO, 1.5);
        assert!((o - cam.eye()).length() < 1e-3);
        let to_target = (cam.target() - o).normalize();
        assert!(d.dot(to_target) > 0.9999, "{d} vs {to_target}");
        // a point right of centre projects right, one above projects up
        let v = cam.view();
        let right = Vec3::new(v.x_axis.x, v.y_axis.x, v.z_axis.x);
        assert!(cam.project(cam.target() + right * 10.0, 1.5).unwrap().x > 0.0);
        assert!(cam.project(cam.target() + Vec3::Y * 10.0, 1.5).unwrap().y > 0.0);
    }

    #[test]
    fn picking_takes_the_nearest_hit_along_the_ray() {
        let cam = OrbitCamera { target_mm: [0.0; 3], ..Default::default() };
        let pts = vec![(7, Vec3::new(0.0, 0.0, 0.0)), (3, cam.eye() * 0.5), (9, Vec3::new(200.0, 0.0, 0.0))];
        let (o, d) = cam.ray(Vec2::ZERO, 1.0);
        assert_eq!(pick(&pts, o, d, 5.0), Some(3));
        assert_eq!(pick(&pts[..1], o, d, 5.0), Some(7));
        // a ray through the point projected from marker 9 picks 9
        let ndc = cam.project(pts[2].1, 1.0).unwrap();
        let (o, d) = cam.ray(ndc, 1.0);
        assert_eq!(pick(&pts, o, d, 5.0), Some(9));
        assert_eq!(pick(&pts, o, -d, 5.0), None, "behind the eye");
    }

    #[test]
    fn pan_and_zoom_move_the_camera() {
        let mut cam = OrbitCamera::default();
        let d = cam.distance_mm;
        cam.zoom(2.0);
        assert!((cam.distance_mm - d / 2.0).abs() < 1e-3);
        cam.zoom(f32::NAN);
        assert!((cam.distance_mm - d / 2.0).abs() < 1e-3);
        let before = cam.project(Vec3::ZERO, 1.0).unwrap();
        cam.pan(Vec2::new(50.0, 0.0), 500.0);
        let after = cam.project(Vec3::ZERO, 1.0).unwrap();
        assert!(after.x > before.x, "dragging right moves the scene right: {before} -> {after}");
        cam.orbit(0.0, 10.0);
        assert!(cam.pitch <= 1.55);
    }

    #[test]
    fn error_colours_run_green_to_red() {
        assert_eq!(error_color(0.0, 10.0)[0], 0.0);
        assert_eq!(error_color(10.0, 10.0)[1], 0.0);
        assert_eq!(error_color(f32::NAN, 10.0), error_color(0.0, 10.0));
    }

    #[test]
    fn bounds_ignore_missing_samples() {
        let t = take();
        let (c, r) = bounds(&t).unwrap();
        assert_eq!(c, Vec3::new(10.0, 0.0, 0.0));
        assert!((r - 10.0).abs() < 1e-4);
        let (c0, _) = frame_bounds(&t, 0).unwrap();
        assert_eq!(c0, Vec3::new(5.0, 0.0, 0.0));
    }
}
