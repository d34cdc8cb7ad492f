//! Integration tests: every input is read through one bounded reader (issue 22). Named pipes,
//! devices and files above their kind's limit end in one line and exit 1 at once, without
//! reading (the built binary runs under a 10 s hang guard and a 100 MB data limit); a character's URIs stay inside its folder; TRC frame numbers are checked; edits
//! sidecars in UTF-16 or with a byte-order mark load; a C3D's repeated labels are made unique.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use handover::io::{self, c3d, trc};
use handover::layout::HandLayout;
use handover::method::align::align_take;
use handover::method::edits::Edits;
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::method::synth::{self, SynthOptions};
use handover::rig::character::Character;
use handover::rig::export::{ExportOptions, export};
use handover::take::Take;
use handover::work::Work;

use crate::common::s;

/// A refusal that is not at once is a hang.
const LIMIT: Duration = Duration::from_secs(10);
/// What a refused special input may take, generously (the issue asks for 2 s).
const QUICK: Duration = Duration::from_secs(2);
/// The memory a refused special input may take (the issue asks for a peak under 100 MB): the
/// child's data limit (`RLIMIT_DATA`, its heap and private writable mappings), so an
/// allocation past it fails and the child aborts instead of exiting 1. `ru_maxrss` cannot
/// measure it: a child spawned with `CLONE_VM` keeps the high-water mark of the test process it
/// shared memory with until its exec, hundreds of MB while other tests run.
const PEAK_BYTES: libc::rlim_t = 100 * 1000 * 1000;

/// 2 GiB: above every kind's limit.
const BIG: u64 = 2 << 30;

struct Ran {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    took: Duration,
}

/// Runs `handover args` under a data limit of [`PEAK_BYTES`], killed past [`LIMIT`] (then the
/// test fails); its exit code, stdout, stderr and wall time.
#[cfg(unix)]
#[expect(clippy::zombie_processes, reason = "the child is reaped by wait4, polled against the limit")]
fn run(dir: &Path, args: &[&str]) -> Ran {
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let (out_path, err_path) = (dir.join(format!("stdout-{n}.txt")), dir.join(format!("stderr-{n}.txt")));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_handover"));
    // SAFETY: setrlimit is async-signal-safe; the closure touches nothing else
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit { rlim_cur: PEAK_BYTES, rlim_max: PEAK_BYTES };
            if libc::setrlimit(libc::RLIMIT_DATA, &lim) == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
    let child = cmd
        .args(args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("the handover binary runs");
    let pid = child.id() as libc::pid_t;
    let t0 = Instant::now();
    loop {
        let mut status = 0;
        // SAFETY: pid is our own child, not yet reaped (std's Child is never waited on here)
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, std::ptr::null_mut()) };
        assert!(r >= 0, "wait4: {}", std::io::Error::last_os_error());
        if r == pid {
            let took = t0.elapsed();
            let code = std::process::ExitStatus::from_raw(status).code();
            let stdout = std::fs::read_to_string(&out_path).unwrap();
            let stderr = std::fs::read_to_string(&err_path).unwrap();
            return Ran { code, stdout, stderr, took };
        }
        if t0.elapsed() > LIMIT {
            // SAFETY: signalling our own child
            unsafe { libc::kill(pid, libc::SIGKILL) };
            panic!("handover {} ran past {LIMIT:?} (hangs)", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A refusal: exit 1 and one line on stderr holding `want` (`inspect` lists each file's error
/// on stdout and says which failed on stderr), quickly, in little memory.
#[cfg(unix)]
fn assert_refused(dir: &Path, args: &[&str], want: &str) {
    let r = run(dir, args);
    let what = args.join(" ");
    assert_eq!(r.code, Some(1), "handover {what}: {}", r.stderr);
    let line = r.stderr.strip_suffix('\n').unwrap_or(&r.stderr);
    assert!(!line.is_empty() && !line.contains('\n'), "handover {what}: not one line:\n{}", r.stderr);
    let said = if args[0] == "inspect" { &r.stdout } else { line };
    assert!(said.contains(want), "handover {what}: {said}\nwanted {want}");
    assert!(r.took < QUICK, "handover {what} took {:?}", r.took);
}

#[cfg(unix)]
fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo {}", p.display());
}

/// `bytes` followed by a hole up to [`BIG`] bytes: a file of the format that reads as huge.
fn sparse(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    std::fs::OpenOptions::new().write(true).open(&p).unwrap().set_len(BIG).unwrap();
    p
}

/// The files a reconstruction and a fit read: a database and a take of a 2-finger synthetic
/// hand, the demo hand's take and character, and an edits sidecar and a mapping file.
struct Inputs {
    dir: tempfile::TempDir,
    db: PathBuf,
    input: PathBuf,
    markers: PathBuf,
    character: PathBuf,
}

fn inputs() -> Inputs {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { fingers: 2, joints: 3, ..Default::default() };
    let take = synth::hand_take(40, 3, &o);
    let (align, cands) = synth::names(&take);
    let al = align_take(&take, &align, &cands).unwrap();
    let layout = HandLayout {
        side: handover::layout::Side::Left,
        preset: "explicit".into(),
        align,
        candidates: cands,
        places: vec![],
    };
    let db = PoseDb::build(&layout, &[al], vec![], &BuildOptions::new(6), Work::none()).unwrap();
    let db_path = dir.path().join("hand.hodb");
    db.save(&db_path).unwrap();
    let input = dir.path().join("input.trc");
    trc::write(&synth::hand_take(4, 11, &o), &input).unwrap();
    let hand = handover::demo::HandSkeleton::left();
    let motion = handover::demo::hand_motion(&hand, 5, 0.05);
    let markers = dir.path().join("demo.trc");
    trc::write(&handover::demo::motion_take(&hand, &motion), &markers).unwrap();
    let character = dir.path().join("demo.glb");
    std::fs::write(&character, handover::demo::character_glb(&hand)).unwrap();
    Inputs { db: db_path, input, markers, character, dir }
}

/// `reconstruct` with `db`, `input` and (when given) `edits`.
fn reconstruct<'a>(out: &'a str, db: &'a str, input: &'a str, edits: Option<&'a str>) -> Vec<&'a str> {
    let mut v = vec!["reconstruct", "--db", db, "--input", input, "--set", "F0J2,F1J2", "--out", out];
    if let Some(e) = edits {
        v.extend(["--edits", e]);
    }
    v
}

/// `fit` with `markers`, `character` and (when given) `mapping`.
fn fit<'a>(out: &'a str, markers: &'a str, character: &'a str, mapping: Option<&'a str>) -> Vec<&'a str> {
    let mut v = vec!["fit", "--markers", markers, "--character", character, "--out", out];
    if let Some(m) = mapping {
        v.extend(["--mapping", m]);
    }
    v
}

#[cfg(unix)]
#[test]
fn pipes_and_devices_are_refused_at_once_wherever_an_input_goes() {
    let i = inputs();
    let d = i.dir.path();
    let fifo = d.join("pipe.trc");
    mkfifo(&fifo);
    let out = d.join("out.trc");
    let glb = d.join("out.glb");
    let (db, input, markers, character) = (s(&i.db), s(&i.input), s(&i.markers), s(&i.character));
    for (special, kind) in [(s(&fifo), "a named pipe (FIFO)"), ("/dev/zero", "a character device")] {
        let want = format!("cannot read {kind}, not a regular file: {special}");
        assert_refused(d, &["inspect", special], &want);
        assert_refused(d, &reconstruct(s(&out), special, input, None), &want);
        assert_refused(d, &reconstruct(s(&out), db, special, None), &want);
        assert_refused(d, &reconstruct(s(&out), db, input, Some(special)), &want);
        assert_refused(d, &fit(s(&glb), special, character, None), &want);
        assert_refused(d, &fit(s(&glb), markers, special, None), &want);
        assert_refused(d, &fit(s(&glb), markers, character, Some(special)), &want);
    }
    assert!(!out.exists() && !glb.exists());
}

#[cfg(unix)]
#[test]
fn two_gigabyte_files_of_every_format_are_refused_before_they_are_read() {
    let i = inputs();
    let d = i.dir.path();
    let take = Take::from_raw(handover::take::RawTake {
        format: "test",
        markers: vec!["a".into()],
        rate_hz: 100.0,
        first_frame: 1,
        units: handover::take::Units::Mm,
        up: handover::take::UpAxis::Y,
        pos: vec![[1.0, 2.0, 3.0]],
        present: vec![true],
        source: None,
        side: None,
    })
    .unwrap();
    let captures = [
        ("big.c3d", c3d::to_bytes(&take).unwrap()),
        ("big.trc", trc::to_string(&take).unwrap().into_bytes()),
        ("big.csv", b"Format Version,1.23,Take Name,x\n".to_vec()),
        ("big.tsv", b"NO_OF_FRAMES\t1\n".to_vec()),
        ("plain.csv", b"a-X,a-Y,a-Z\n1,2,3\n".to_vec()),
        ("big.bvh", b"HIERARCHY\nROOT a\n{\n".to_vec()),
    ];
    let capture_limit = "the file is 2 GiB, above the 1 GiB limit for a capture";
    for (name, bytes) in &captures {
        let p = sparse(d, name, bytes);
        assert_refused(d, &["inspect", s(&p)], &format!("{capture_limit}: {}", p.display()));
        assert_refused(d, &fit(s(&d.join("o.glb")), s(&p), s(&i.character), None), capture_limit);
    }
    let db = sparse(d, "big.hodb", &std::fs::read(&i.db).unwrap()[..64]);
    let db_limit = format!("the file is 2 GiB, above the 1 GiB limit for a pose database: {}", db.display());
    assert_refused(d, &["inspect", s(&db)], &db_limit);
    let out = d.join("out.trc");
    assert_refused(d, &reconstruct(s(&out), s(&db), s(&i.input), None), &db_limit);
    let edits = sparse(d, "big.edits.json", b"{\"version\": 1, \"edits\": [");
    let want = format!("the file is 2 GiB, above the 4 MiB limit for an edits sidecar: {}", edits.display());
    assert_refused(d, &reconstruct(s(&out), s(&i.db), s(&i.input), Some(s(&edits))), &want);
    let glb_out = d.join("o.glb");
    for (name, head) in [("big.glb", &b"glTF\x02\0\0\0"[..]), ("big.gltf", b"{\"asset\": {")] {
        let p = sparse(d, name, head);
        let want = format!("the file is 2 GiB, above the 512 MiB limit for a character: {}", p.display());
        assert_refused(d, &fit(s(&glb_out), s(&i.markers), s(&p), None), &want);
    }
    let mapping = sparse(d, "big.json", b"{\"left\": {");
    let want = format!("the file is 2 GiB, above the 1 MiB limit for a mapping file: {}", mapping.display());
    assert_refused(d, &fit(s(&glb_out), s(&i.markers), s(&i.character), Some(s(&mapping))), &want);
    assert!(!out.exists() && !glb_out.exists());
}

/// The synthetic character as a `.gltf` in `dir/sub/` with its buffer in `sub/in.bin`.
fn gltf_in_a_folder() -> (tempfile::TempDir, PathBuf, PathBuf, handover::rig::fit::HandFit) {
    let (dir, input, ch, fit) = crate::rig::synth_fit(true);
    let gltf = dir.path().join("sub").join("in.gltf");
    std::fs::create_dir_all(gltf.parent().unwrap()).unwrap();
    export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &gltf).unwrap();
    (dir, gltf, input, fit)
}

fn with_uri(gltf: &Path, key: &str, uri: &str) {
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(gltf).unwrap()).unwrap();
    match key {
        "buffers" => doc["buffers"][0]["uri"] = uri.into(),
        _ => {
            doc["images"] = serde_json::json!([{ "uri": uri }]);
            doc["textures"] = serde_json::json!([{"source": 0}]);
        }
    }
    std::fs::write(gltf, serde_json::to_vec(&doc).unwrap()).unwrap();
}

fn base64(b: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in b.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            s.push(if k <= c.len() { A[(n >> (18 - 6 * k) & 63) as usize] as char } else { '=' });
        }
    }
    s
}

#[cfg(unix)]
#[test]
fn buffer_uris_outside_the_characters_folder_are_refused_naming_the_uri() {
    let (dir, gltf, _, _) = gltf_in_a_folder();
    let bin = gltf.with_file_name("in.bin");
    let secret = dir.path().join("secret.bin");
    std::fs::copy(&bin, &secret).unwrap();
    std::os::unix::fs::symlink(&secret, gltf.with_file_name("link.bin")).unwrap();
    let abs = secret.display().to_string();
    for (uri, why) in [
        ("../secret.bin", "leads out of the character's folder (..)"),
        ("%2e%2e/secret.bin", "leads out of the character's folder (..)"),
        (abs.as_str(), "is an absolute path"),
        (&format!("file://{abs}"), "uses the file: scheme"),
        ("http://example.com/secret.bin", "names a web address"),
        ("link.bin", "leads out of the character's folder through a link"),
    ] {
        with_uri(&gltf, "buffers", uri);
        let e = Character::load(&gltf).err().unwrap_or_else(|| panic!("{uri} was read"));
        let want = format!(
            "glTF: the URI {uri:?} {why}; a buffer or image must be a file in the character's folder or a data: URI, in {}",
            gltf.display()
        );
        assert_eq!(e.to_string(), want);
    }
    // inside the folder, a file above the limit or a pipe is refused before it is read
    let big = sparse(gltf.parent().unwrap(), "big.bin", b"");
    let fifo = gltf.with_file_name("pipe.bin");
    mkfifo(&fifo);
    for (uri, want) in [
        (
            "big.bin",
            format!(
                "the file is 2 GiB, above the 512 MiB limit for a character's buffer or image: {}",
                big.display()
            ),
        ),
        ("pipe.bin", format!("cannot read a named pipe (FIFO), not a regular file: {}", fifo.display())),
    ] {
        with_uri(&gltf, "buffers", uri);
        assert_eq!(Character::load(&gltf).err().map(|e| e.to_string()), Some(want));
    }
    // inside the folder, percent-encoded, or as a data: URI, it loads
    std::fs::rename(&bin, gltf.with_file_name("in 1.bin")).unwrap();
    with_uri(&gltf, "buffers", "in%201.bin");
    Character::load(&gltf).unwrap();
    let data = format!("data:application/octet-stream;base64,{}", base64(&std::fs::read(&secret).unwrap()));
    with_uri(&gltf, "buffers", &data);
    Character::load(&gltf).unwrap();
}

#[cfg(unix)]
#[test]
fn image_uris_outside_the_folder_are_not_packed_into_the_export() {
    let (dir, gltf, _, fit) = gltf_in_a_folder();
    std::fs::write(dir.path().join("secret.png"), b"the secret").unwrap();
    std::os::unix::fs::symlink("/dev/zero", gltf.with_file_name("zero.png")).unwrap();
    let out = dir.path().join("out.glb");
    for (uri, why) in
        [("../secret.png", "leads out of the character's folder (..)"), ("zero.png", "through a link")]
    {
        with_uri(&gltf, "images", uri);
        let ch = Character::load(&gltf).unwrap();
        let e = export(&gltf, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &out).unwrap_err();
        let e = e.to_string();
        assert!(e.contains(&format!("the URI {uri:?}")) && e.contains(why) && !e.contains('\n'), "{e}");
        assert!(!out.exists(), "nothing written");
    }
}

/// A TRC of one marker whose rows carry the frame numbers `frames`.
fn trc_numbered(frames: &[&str]) -> String {
    let mut s = format!(
        "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n100\t100\t{}\t1\tmm\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n\n",
        frames.len()
    );
    for (i, f) in frames.iter().enumerate() {
        s += &format!("{f}\t0\t{i}\t0\t0\n");
    }
    s
}

#[test]
fn trc_frame_numbers_must_increase_and_gaps_are_missing_frames() {
    for (frames, want) in [
        (
            &["1000", "999", "998"][..],
            "frame number 999 at line 8 does not follow 1000: frame numbers must increase",
        ),
        (&["1", "2", "2", "3"], "frame number 2 at line 9 does not follow 2: frame numbers must increase"),
        (&["1", "1.5", "2"], "bad frame number \"1.5\" at line 8: frame numbers are whole numbers"),
        (&["1", "2", "x"], "bad frame number \"x\" at line 9: frame numbers are whole numbers"),
        (
            &["1", "2", "9"],
            "the frame numbers skip 6 frames (from 2 to 9 at line 9), more than the 3 rows the file holds",
        ),
    ] {
        let e = trc::from_str(&trc_numbered(frames)).unwrap_err().to_string();
        assert_eq!(e, want, "{frames:?}");
    }
    // a gap: the frames it skips are missing, every row at the frame it names
    let raw = trc::from_str(&trc_numbered(&["10", "11", "13", "14"])).unwrap();
    assert_eq!((raw.first_frame, raw.present.as_slice()), (10, &[true, true, false, true, true][..]));
    assert_eq!(raw.pos.iter().map(|p| p[0]).collect::<Vec<_>>(), [0.0, 1.0, 0.0, 2.0, 3.0]);
    // through the loader, naming the file
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("down.trc");
    std::fs::write(&p, trc_numbered(&["5", "4"])).unwrap();
    let e = io::load(&p).unwrap_err().to_string();
    assert!(e.starts_with("TRC: frame number 4 at line 8") && e.ends_with("down.trc"), "{e}");
}

#[test]
fn an_edits_sidecar_with_a_byte_order_mark_or_in_utf16_loads() {
    use handover::layout::Finger;
    use handover::method::edits::{Edit, EditKind, Limits};
    let edits = Edits { edits: vec![Edit { first: 2, last: 5, blend: 1, kind: EditKind::Hold }] };
    let lim = Limits { frames: 10, poses: 4, fingers: vec![Finger::Index], markers: Vec::new() };
    let json = edits.to_json();
    let dir = tempfile::tempdir().unwrap();
    let utf16 = |le: bool| -> Vec<u8> {
        let bom: [u8; 2] = if le { [0xFF, 0xFE] } else { [0xFE, 0xFF] };
        bom.into_iter()
            .chain(json.encode_utf16().flat_map(|u| if le { u.to_le_bytes() } else { u.to_be_bytes() }))
            .collect()
    };
    let bom8: Vec<u8> = b"\xEF\xBB\xBF".iter().copied().chain(json.bytes()).collect();
    for (name, bytes) in
        [("bom.edits.json", bom8), ("le.edits.json", utf16(true)), ("be.edits.json", utf16(false))]
    {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let got = Edits::load(&p, &lim).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(got, edits, "{name}");
    }
}

#[test]
fn a_c3ds_repeated_labels_are_made_unique_with_a_note() {
    let raw = |names: &[&str]| handover::take::RawTake {
        format: "test",
        markers: names.iter().map(|n| n.to_string()).collect(),
        rate_hz: 100.0,
        first_frame: 1,
        units: handover::take::Units::Mm,
        up: handover::take::UpAxis::Y,
        pos: (0..names.len()).map(|i| [i as f32, 0.0, 0.0]).collect(),
        present: vec![true; names.len()],
        source: None,
        side: None,
    };
    // written with distinct labels of one length, then made the same in the file's bytes
    let take = Take::from_raw(raw(&["LANK", "VMID", "LANX", "VMIX", "VMIY", "LANK#2x"])).unwrap();
    let mut bytes = c3d::to_bytes(&take).unwrap();
    for (from, to) in
        [(&b"LANX"[..], &b"LANK"[..]), (b"VMIX", b"VMID"), (b"VMIY", b"VMID"), (b"LANK#2x", b"LANK#2 ")]
    {
        let at = bytes.windows(from.len()).position(|w| w == from).unwrap();
        bytes[at..at + from.len()].copy_from_slice(to);
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("two.c3d");
    std::fs::write(&p, &bytes).unwrap();
    let (_, t) = io::load(&p).unwrap();
    // a number already taken (LANK#2 is a label of its own) is skipped
    assert_eq!(t.markers, ["LANK", "VMID", "LANK#3", "VMID#2", "VMID#3", "LANK#2"]);
    assert_eq!(
        t.notes,
        [
            "repeated point labels made unique: LANK 2 times (now LANK, LANK#3); VMID 3 times (now VMID, VMID#2, VMID#3)"
        ]
    );
    // every point kept, each by either name
    assert_eq!(t.get(0, t.marker_index("LANK#3").unwrap()).map(|v| v.x), Some(2.0));
    assert_eq!(t.select_markers(&["LANK", "LANK#3"]).unwrap().n_markers(), 2);
    // inspect shows the note
    let out = Command::new(env!("CARGO_BIN_EXE_handover")).args(["inspect", s(&p)]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("  note: repeated point labels made unique: LANK 2 times"),
        "{text}"
    );
}

#[test]
fn an_analog_only_c3d_has_no_marker_data() {
    let take = Take::from_raw(handover::take::RawTake {
        format: "test",
        markers: vec!["a".into()],
        rate_hz: 100.0,
        first_frame: 1,
        units: handover::take::Units::Mm,
        up: handover::take::UpAxis::Y,
        pos: vec![[1.0, 2.0, 3.0]],
        present: vec![true],
        source: None,
        side: None,
    })
    .unwrap();
    let mut bytes = c3d::to_bytes(&take).unwrap();
    // header words 2 and 3: no points, 4 analog values a frame (where the point was)
    bytes[2..4].copy_from_slice(&0u16.to_le_bytes());
    bytes[4..6].copy_from_slice(&4u16.to_le_bytes());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("emg.c3d");
    std::fs::write(&p, &bytes).unwrap();
    let e = io::load(&p).unwrap_err().to_string();
    assert_eq!(e, format!("C3D: no marker data (analog only) in {}", p.display()));
    let out = Command::new(env!("CARGO_BIN_EXE_handover")).args(["inspect", s(&p)]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("error: C3D: no marker data (analog only)"), "{text}");
}
