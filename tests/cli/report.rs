//! `sim --report`, `report` and `animate`, and the report in a real browser (headless
//! Chromium): the drawn end-effector must be where `timeseries.csv` puts it.

use std::path::{Path, PathBuf};
use std::process::Command;

use spacemanip_model::{Model, Params, Vec6};

use crate::common::{ON_OFF_50_HZ, PD_SHORT, bin, config, sim, stderr};

const SHORT: &[&str] = &["--set", "integrator.t_end=1.5", "--report"];

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A short paper run with its report, in a fresh directory.
fn short_run() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = sim(&config("paper.toml"), &out, SHORT);
    assert!(o.status.success(), "{}", stderr(&o));
    (dir, out)
}

/// The text between `start` and the next `end` after it.
fn between<'a>(text: &'a str, start: &str, end: &str) -> &'a str {
    let i = text.find(start).unwrap_or_else(|| panic!("no {start:?}")) + start.len();
    &text[i..i + text[i..].find(end).unwrap()]
}

/// The value of attribute `name` in the tag `tag` (its text up to `>`).
fn attr(tag: &str, name: &str) -> f64 {
    between(tag, &format!(" {name}=\""), "\"")
        .parse()
        .unwrap_or_else(|e| panic!("{name} in {tag}: {e}"))
}

/// The model of the run, from the plant in summary.json (not from the report).
fn model_of(run: &Path) -> Model {
    let p = &read_json(&run.join("summary.json"))["scenario"]["plant"];
    let arr = |k: &str| -> Vec<f64> {
        p[k].as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let three = |k: &str| -> [f64; 3] { arr(k).try_into().unwrap() };
    Model::new(Params {
        mount: arr("mount").try_into().unwrap(),
        l: three("l"),
        lc: three("lc"),
        m0: p["m0"].as_f64().unwrap(),
        i0: p["i0"].as_f64().unwrap(),
        m: three("m"),
        i: three("i"),
        thruster_arm: p["thruster_arm"].as_f64().unwrap(),
        thrusters: serde_json::from_value(p["thrusters"].clone()).unwrap(),
    })
    .unwrap()
}

/// `q` of the row of `timeseries.csv` at time `t` (a recorded time, printed to at most
/// 6 decimals: the recorder's `0.35000000000000003` is the page's `0.35`).
fn q_at(run: &Path, t: &str) -> Vec6 {
    let t: f64 = t.parse().unwrap();
    let csv = std::fs::read_to_string(run.join("timeseries.csv")).unwrap();
    let row = csv
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap())
                .collect::<Vec<f64>>()
        })
        .find(|v| (v[0] - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no row at t = {t}"));
    Vec6::from_column_slice(&row[1..7])
}

#[test]
fn sim_report_and_report_command_write_the_same_self_contained_page() {
    let (_tmp, run) = short_run();
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    for external in [" src=", "href=\"http", "@import", "url(http", "<link"] {
        assert!(!page.contains(external), "external reference {external:?}");
    }
    // Static content, visible without JavaScript: 14 figures, the summary, the scenario.
    assert_eq!(page.matches("<figure class=\"plot\"").count(), 14);
    assert_eq!(page.matches("<svg").count(), 15, "14 figures and the robot");
    assert!(page.contains("<table id=\"summary\">"));
    assert!(page.contains("<td>status</td><td>ok</td>"));
    assert!(page.contains("[integrator]"), "the scenario as TOML");
    // The controls need the script: hidden (and kept hidden by the CSS) until it runs.
    assert!(page.contains("<div id=\"controls\" hidden>"));
    assert!(page.contains("[hidden] { display: none !important; }"));
    // `report` re-renders everything from the files of the run: the same page.
    std::fs::remove_file(run.join("report.html")).unwrap();
    let o = bin().arg("report").arg(&run).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let again = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert_eq!(
        between(&again, "id=\"data\">", "</script>"),
        between(&page, "id=\"data\">", "</script>")
    );
    assert_eq!(again.matches("<figure class=\"plot\"").count(), 14);
    assert_eq!(
        again, page,
        "the report of the files equals the report of the run"
    );
}

#[test]
fn report_of_a_directory_without_a_run_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = bin().arg("report").arg(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("summary.json"), "{}", stderr(&o));
}

#[test]
fn animate_writes_one_gif_frame_per_tenth_of_a_second() {
    let (_tmp, run) = short_run();
    let gif = run.join("robot.gif");
    let o = bin()
        .args(["animate"])
        .arg(&run)
        .arg("--gif")
        .arg(&gif)
        .args(["--fps", "10", "--width", "200"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(&gif).unwrap()).unwrap();
    assert_eq!(d.width(), 200);
    let mut frames = 0;
    let mut distinct = std::collections::HashSet::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!(f.delay, 10, "1/10 s per frame, in 1/100 s");
        distinct.insert(f.buffer.to_vec());
        frames += 1;
    }
    assert_eq!(frames, 16, "t = 0, 0.1, …, 1.5 s");
    assert!(
        distinct.len() > 8,
        "the robot moves: {} distinct frames",
        distinct.len()
    );
    let o = bin()
        .arg("animate")
        .arg(&run)
        .arg("--gif")
        .arg(&gif)
        .args(["--fps", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// A short run of the 3-D free-flyer (`configs/robots/freeflyer_arm3.urdf`, twelve
/// thrusters) with its report, in a fresh directory.
fn short_robot_run() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let urdf = crate::common::root().join("configs/robots/freeflyer_arm3.urdf");
    let out = robot_run_of(dir.path(), &urdf, &[]);
    (dir, out)
}

/// `configs/robots/freeflyer_arm3.urdf` with visuals: the hand-made boxes of `tests/meshes`
/// (`package://meshes/…`, found with `--package-path tests`) on its links — a green OBJ box
/// on link `fore_mid` (fixed to `fore` half way along it), the red COLLADA box on
/// `upper`, the binary STL on `upper0`, a box primitive on `base` — and on `fore` every mesh
/// of the bad corpus and a missing one.
const MESH_VISUALS: &[(&str, &str)] = &[
    (
        "fore_mid",
        r#"<visual><geometry><mesh filename="package://meshes/good/box.obj" scale="1 1.5 1.5"/></geometry><material name="green"><color rgba="0.1 0.8 0.1 1"/></material></visual>"#,
    ),
    (
        "upper",
        r#"<visual><origin xyz="0.15 0 0"/><geometry><mesh filename="package://meshes/good/box.dae"/></geometry></visual>"#,
    ),
    (
        "upper0",
        r#"<visual><geometry><mesh filename="package://meshes/good/box_binary.stl" scale="0.4 1 1"/></geometry></visual>"#,
    ),
    (
        "base",
        r#"<visual><geometry><box size="0.9 0.9 0.9"/></geometry><material name="grey"><color rgba="0.6 0.6 0.65 0.5"/></material></visual>"#,
    ),
    (
        "fore",
        r#"<visual><geometry><mesh filename="package://meshes/bad/truncated.stl"/></geometry></visual>
    <visual><geometry><mesh filename="package://meshes/bad/count_too_large.stl"/></geometry></visual>
    <visual><geometry><mesh filename="package://meshes/bad/latin1.obj"/></geometry></visual>
    <visual><geometry><mesh filename="package://meshes/bad/external.dae"/></geometry></visual>
    <visual><geometry><mesh filename="package://meshes/bad/dtd.dae"/></geometry></visual>
    <visual><geometry><mesh filename="package://meshes/missing.stl"/></geometry></visual>"#,
    ),
];

/// The bad meshes of [`MESH_VISUALS`], each with a word its warning must carry.
const BAD_MESHES: &[(&str, &str)] = &[
    ("bad/truncated.stl", "truncated"),
    ("bad/count_too_large.stl", "counts 1000 triangles"),
    ("bad/latin1.obj", "not UTF-8"),
    ("bad/external.dae", "other.dae#box"),
    ("bad/dtd.dae", "document type"),
    ("missing.stl", "not found"),
];

/// The URDF of [`MESH_VISUALS`], written into `dir`.
fn mesh_urdf(dir: &Path) -> PathBuf {
    let mut text =
        std::fs::read_to_string(crate::common::root().join("configs/robots/freeflyer_arm3.urdf"))
            .unwrap();
    for (link, visual) in MESH_VISUALS {
        let (open, close) = (format!("<link name=\"{link}\">"), "</link>");
        if text.contains(&open) {
            let i = text.find(&open).unwrap() + open.len();
            let j = i + text[i..].find(close).unwrap();
            text.insert_str(j, &format!("  {visual}\n  "));
        } else {
            let i = text.rfind("</robot>").unwrap();
            text.insert_str(
                i,
                &format!(
                    "  <joint name=\"{link}_joint\" type=\"fixed\"><parent link=\"fore\"/><child link=\"{link}\"/><origin xyz=\"0.25 0 0\"/></joint>\n  <link name=\"{link}\">\n    {visual}\n  </link>\n"
                ),
            );
        }
    }
    let path = dir.join("arm_with_meshes.urdf");
    std::fs::write(&path, text).unwrap();
    path
}

/// A short run of the free-flyer with [`MESH_VISUALS`] and its report (`--package-path
/// tests`); its standard error.
fn mesh_robot_run() -> (tempfile::TempDir, PathBuf, PathBuf, String) {
    let dir = tempfile::tempdir().unwrap();
    let urdf = mesh_urdf(dir.path());
    let tests = crate::common::root().join("tests");
    let out = robot_run_of(
        dir.path(),
        &urdf,
        &["--package-path", tests.to_str().unwrap()],
    );
    let err = std::fs::read_to_string(dir.path().join("stderr.txt")).unwrap();
    (dir, out, urdf, err)
}

/// A short run of the free-flyer of `urdf` with its report into `dir/run`; `sim`'s standard
/// error in `dir/stderr.txt`.
fn robot_run_of(dir: &Path, urdf: &Path, args: &[&str]) -> PathBuf {
    let mut toml = format!(
        "name = \"ff-report\"\nseed = 2\n[robot]\nurdf = {:?}\nroot = \"free-flyer\"\n\
         thrusters = \"bidirectional\"\n",
        urdf.display().to_string()
    );
    // Twelve thrusters: two on each face of the box, pushing tangentially.
    for (k, (p, d)) in [
        ([0.5, 0.3, 0.0], [0.0, 0.0, 1.0]),
        ([0.5, -0.3, 0.0], [0.0, 0.0, 1.0]),
        ([-0.5, 0.3, 0.0], [0.0, 0.0, 1.0]),
        ([-0.5, -0.3, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.5, 0.3], [1.0, 0.0, 0.0]),
        ([0.0, 0.5, -0.3], [1.0, 0.0, 0.0]),
        ([0.0, -0.5, 0.3], [1.0, 0.0, 0.0]),
        ([0.0, -0.5, -0.3], [1.0, 0.0, 0.0]),
        ([0.3, 0.0, 0.5], [0.0, 1.0, 0.0]),
        ([-0.3, 0.0, 0.5], [0.0, 1.0, 0.0]),
        ([0.3, 0.0, -0.5], [0.0, 1.0, 0.0]),
        ([-0.3, 0.0, -0.5], [0.0, 1.0, 0.0]),
    ]
    .iter()
    .enumerate()
    {
        toml += &format!(
            "[[robot.thruster]]\nname = \"t{}\"\nposition = {p:?}\ndirection = {d:?}\n",
            k + 1
        );
    }
    toml += "[[task]]\nkind = \"base-pose\"\n\
             [[task]]\nkind = \"position\"\nframe = \"ee\"\n\
             trajectory = { kind = \"quintic\", by = [0.05, 0.03, -0.02], duration = 1.0 }\n\
             [disturbance]\nmean = [0.3, 0.5, 0.1]\n\
             [initial]\njoints = { shoulder_pitch = 0.5, elbow = 1.0 }\n\
             [integrator]\nt_end = 0.6\n";
    let scenario = dir.join("ff.toml");
    std::fs::write(&scenario, toml).unwrap();
    let out = dir.join("run");
    let mut all = vec!["--report"];
    all.extend(args);
    let o = sim(&scenario, &out, &all);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(dir.join("stderr.txt"), stderr(&o)).unwrap();
    out
}

/// The end-effector's world position at the recorded `t`, from `spacemanip model --urdf`
/// (the model, not the report's drawing code).
fn robot_ee_at(run: &Path, t: &str) -> [f64; 3] {
    frame_at(
        run,
        &crate::common::root().join("configs/robots/freeflyer_arm3.urdf"),
        "ee",
        t,
    )
}

/// Frame `frame`'s world position at the recorded `t` of a run of `urdf`, from `spacemanip
/// model --urdf`.
fn frame_at(run: &Path, urdf: &Path, frame: &str, t: &str) -> [f64; 3] {
    let t: f64 = t.parse().unwrap();
    let csv = std::fs::read_to_string(run.join("timeseries.csv")).unwrap();
    let row: Vec<String> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect::<Vec<_>>())
        .find(|v| (v[0].parse::<f64>().unwrap() - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no row at t = {t}"));
    let q = row[1..11].join(",");
    let o = bin()
        .arg("model")
        .arg("--urdf")
        .arg(urdf)
        .args([
            "--root",
            "free-flyer",
            "--q",
            &q,
            "--v",
            "0,0,0,0,0,0,0,0,0",
        ])
        .args(["--frame", frame])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p = doc["frame_position"].as_array().unwrap();
    std::array::from_fn(|k| p[k].as_f64().unwrap())
}

/// The embedded data of a report page.
fn page_data(page: &str) -> serde_json::Value {
    serde_json::from_str(between(page, "id=\"data\">", "</script>")).unwrap()
}

#[test]
fn a_urdf_robot_report_is_a_3d_scene_of_the_model() {
    let (_tmp, run) = short_robot_run();
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    for external in [" src=", "href=\"http", "@import", "url(http", "<link"] {
        assert!(!page.contains(external), "external reference {external:?}");
    }
    // One figure per thruster and motor (12 + 3), ‖e‖ and the force; the robot drawn.
    let figures = page.matches("<figure class=\"plot\"").count();
    assert_eq!(page.matches("<svg").count(), figures + 1);
    assert!(figures >= 15, "{figures} figures");
    for id in [
        "face6", "flame12", "joint3", "frame1", "links", "force", "desired1", "actual1",
    ] {
        assert!(page.contains(&format!("id=\"{id}\"")), "no #{id}");
    }
    for v in ["xy", "xz", "yz", "iso"] {
        assert!(
            page.contains(&format!("data-view=\"{v}\"")),
            "no {v} button"
        );
    }
    let data = page_data(&page);
    assert_eq!(data["kind"], "scene");
    assert_eq!(data["default_view"], "iso");
    assert_eq!(data["counts"]["thrusters"], 12);
    assert_eq!(data["counts"]["joints"], 3);
    let csv = std::fs::read_to_string(run.join("timeseries.csv")).unwrap();
    let rows = data["rows"].as_array().unwrap();
    assert_eq!(rows.len(), csv.lines().count() - 1);
    // The tracked frame in the data is where the model puts the end-effector.
    let tracked = data["layout"]["tracked"].as_u64().unwrap() as usize;
    for (i, t) in [(0, "0"), (30, "0.3"), (rows.len() - 1, "0.6")] {
        let ee = robot_ee_at(&run, t);
        for k in 0..3 {
            let drawn = rows[i][tracked + k].as_f64().unwrap();
            assert!((drawn - ee[k]).abs() < 2e-6, "t = {t}: {drawn} vs {ee:?}");
        }
    }
    // The static drawing is the last row in the iso view: the end-effector's circle sits at
    // ((−x + y)/√2, (−x − y + 2z)/√6).
    let ee = robot_ee_at(&run, "0.6");
    let circle = between(&page, "<circle id=\"frame1\"", ">");
    let (u, v) = (
        (-ee[0] + ee[1]) / 2f64.sqrt(),
        (-ee[0] - ee[1] + 2.0 * ee[2]) / 6f64.sqrt(),
    );
    assert!((attr(circle, "cx") - u).abs() < 2e-6 && (attr(circle, "cy") - v).abs() < 2e-6);
    // `report` of the files writes the same page.
    std::fs::remove_file(run.join("report.html")).unwrap();
    let o = bin().arg("report").arg(&run).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(run.join("report.html")).unwrap(),
        page
    );
    // The animation, in a chosen view.
    let gif = run.join("robot.gif");
    let o = bin()
        .arg("animate")
        .arg(&run)
        .arg("--gif")
        .arg(&gif)
        .args(["--fps", "10", "--width", "160", "--view", "xz"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut d = gif::DecodeOptions::new()
        .read_info(std::fs::File::open(&gif).unwrap())
        .unwrap();
    assert_eq!(d.width(), 160);
    let mut frames = 0;
    while d.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, 7, "t = 0, 0.1, …, 0.6 s");
    let o = bin()
        .arg("animate")
        .arg(&run)
        .arg("--gif")
        .arg(&gif)
        .args(["--view", "top"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("xy, xz, yz or iso"), "{}", stderr(&o));
}

/// Chromium for the browser test `test`; without it, a failure under CI and otherwise a
/// visible skip.
fn chromium_or_skip(test: &str) -> Option<PathBuf> {
    let found = chromium();
    if found.is_none() {
        let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0");
        assert!(
            !ci,
            "CI is set but chromium is not on PATH (.ci/run installs it)"
        );
        // Written to the process's standard error directly: libtest captures `eprintln!` of
        // a passing test, which would hide that the test checked nothing.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr().lock(),
            "SKIPPED {test}: chromium not on PATH (apt-get install chromium)"
        );
    }
    found
}

/// Headless Chromium, if installed.
fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |d| d.join(name)))
        .find(|p| p.is_file())
}

/// Runs `cmd` (headless Chromium) with a time limit, so that a hung browser fails the test
/// instead of stalling it.
fn run_limited(cmd: &mut Command) -> std::process::Output {
    use std::process::Stdio;
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(child.wait_with_output()));
    match rx.recv_timeout(std::time::Duration::from_secs(120)) {
        Ok(out) => out.expect("chromium's output"),
        Err(_) => {
            let _ = Command::new("kill").arg("-9").arg(pid.to_string()).status();
            panic!("chromium did not finish within 120 s");
        }
    }
}

fn headless(chromium: &Path) -> Command {
    let profile = tempfile::tempdir().unwrap().keep();
    let mut c = Command::new(chromium);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

#[test]
fn browser_draws_the_end_effector_where_the_csv_puts_it() {
    let Some(chromium) = chromium_or_skip("browser_draws_the_end_effector_where_the_csv_puts_it")
    else {
        return;
    };
    let (_tmp, run) = short_run();
    let model = model_of(&run);
    let page = run.join("report.html");
    for t in ["0.35", "1.25"] {
        let url = format!("file://{}#t={t}", page.display());
        let o = run_limited(headless(&chromium).arg("--dump-dom").arg(&url));
        assert!(o.status.success(), "{}", stderr(&o));
        let dom = String::from_utf8(o.stdout).unwrap();
        // What the script drew, read back from the drawing.
        let drawn = between(&dom, "<output id=\"ee-drawn\"", ">");
        assert_eq!(between(drawn, "data-t=\"", "\""), t);
        let ee = model.points(&q_at(&run, t)).end_effector;
        let (x, y) = (attr(drawn, "data-x"), attr(drawn, "data-y"));
        assert!(
            (x - ee.x).abs() < 2e-6 && (y - ee.y).abs() < 2e-6,
            "t = {t}: drawn ({x}, {y}), expected {ee:?}"
        );
        let circle = between(&dom, "<circle id=\"ee\"", ">");
        assert_eq!((attr(circle, "cx"), attr(circle, "cy")), (x, y));
        // Every figure has its cursor at t.
        let t: f64 = t.parse().unwrap();
        let figs: Vec<&str> = dom.split("<figure class=\"plot\"").skip(1).collect();
        assert_eq!(figs.len(), 14);
        for fig in figs {
            let head = &fig[..fig.find('>').unwrap()];
            let expect = attr(head, "data-px0")
                + (t - attr(head, "data-x0")) / (attr(head, "data-x1") - attr(head, "data-x0"))
                    * (attr(head, "data-px1") - attr(head, "data-px0"));
            let line = between(fig, "<line class=\"cursor\"", ">");
            assert!(
                (attr(line, "x1") - expect).abs() < 1e-6,
                "cursor at {} not {expect}",
                attr(line, "x1")
            );
        }
    }
    // Playing (`#t=0.3&play`, 2 s of the browser's virtual time) moves the robot on, and
    // what is drawn still follows the CSV.
    let o = run_limited(
        headless(&chromium)
            .arg("--virtual-time-budget=2000")
            .arg("--dump-dom")
            .arg(format!("file://{}#t=0.3&play", page.display())),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let dom = String::from_utf8(o.stdout).unwrap();
    let drawn = between(&dom, "<output id=\"ee-drawn\"", ">");
    let t = between(drawn, "data-t=\"", "\"");
    assert!(
        t.parse::<f64>().unwrap() > 0.3,
        "playing did not advance: t = {t}"
    );
    let ee = model.points(&q_at(&run, t)).end_effector;
    assert!(
        (attr(drawn, "data-x") - ee.x).abs() < 2e-6 && (attr(drawn, "data-y") - ee.y).abs() < 2e-6
    );

    let shot = run.join("report-screenshot.png");
    let o = run_limited(
        headless(&chromium)
            .arg("--window-size=1280,1700")
            .arg(format!("--screenshot={}", shot.display()))
            .arg(format!("file://{}#t=1.25", page.display())),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    assert_eq!(width, 1280);
    // Keep a copy for a person to look at when asked to.
    if let Some(dir) = std::env::var_os("SPACEMANIP_SCREENSHOT_DIR") {
        std::fs::copy(&shot, Path::new(&dir).join("report-screenshot.png")).unwrap();
    }
}

#[test]
fn browser_draws_a_3d_robot_where_the_model_puts_it_in_every_view() {
    let Some(chromium) =
        chromium_or_skip("browser_draws_a_3d_robot_where_the_model_puts_it_in_every_view")
    else {
        return;
    };
    let (_tmp, run) = short_robot_run();
    let page = run.join("report.html");
    let (r2, r6) = (2f64.sqrt(), 6f64.sqrt());
    for (t, view) in [("0.3", "xz"), ("0.45", "yz"), ("0.2", "iso"), ("0.5", "xy")] {
        let url = format!("file://{}#t={t}&view={view}", page.display());
        let o = run_limited(headless(&chromium).arg("--dump-dom").arg(&url));
        assert!(o.status.success(), "{}", stderr(&o));
        let dom = String::from_utf8(o.stdout).unwrap();
        let drawn = between(&dom, "<output id=\"ee-drawn\"", ">");
        assert_eq!(between(drawn, "data-t=\"", "\""), t);
        assert_eq!(between(drawn, "data-view=\"", "\""), view);
        let ee = robot_ee_at(&run, t);
        for (k, key) in ["data-x", "data-y", "data-z"].iter().enumerate() {
            assert!(
                (attr(drawn, key) - ee[k]).abs() < 2e-6,
                "t = {t}: {key} vs {ee:?}"
            );
        }
        let [x, y, z] = ee;
        let (u, v) = match view {
            "xy" => (x, y),
            "xz" => (x, z),
            "yz" => (y, z),
            _ => ((-x + y) / r2, (-x - y + 2.0 * z) / r6),
        };
        let circle = between(&dom, "<circle id=\"frame1\"", ">");
        assert!(
            (attr(circle, "cx") - u).abs() < 2e-6 && (attr(circle, "cy") - v).abs() < 2e-6,
            "{view}: circle at ({}, {}), expected ({u}, {v})",
            attr(circle, "cx"),
            attr(circle, "cy")
        );
        // The page switched to the view: its button is on, the view box is the view's.
        assert!(
            dom.contains(&format!("data-view=\"{view}\" class=\"on\"")),
            "{view} button"
        );
        assert!(dom.contains(&format!("aria-label=\"the robot, {view} view\"")));
    }
    if let Some(dir) = std::env::var_os("SPACEMANIP_SCREENSHOT_DIR") {
        for view in ["iso", "xz"] {
            let shot = Path::new(&dir).join(format!("report-3d-{view}.png"));
            let o = run_limited(
                headless(&chromium)
                    .arg("--window-size=1280,1400")
                    .arg(format!("--screenshot={}", shot.display()))
                    .arg(format!("file://{}#t=0.6&view={view}", page.display())),
            );
            assert!(o.status.success(), "{}", stderr(&o));
        }
    }
}

#[test]
fn a_robot_with_meshes_embeds_them_and_names_each_bad_one() {
    let (tmp, run, urdf, err) = mesh_robot_run();
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    // Each bad or missing mesh: a warning naming it and what is wrong; the page written.
    for (file, why) in BAD_MESHES {
        let line = err
            .lines()
            .find(|l| l.starts_with("warning: report:") && l.contains(file))
            .unwrap_or_else(|| panic!("no warning about {file}: {err}"));
        assert!(line.contains(why), "{line}");
        assert!(page.contains(file), "the page lists {file}");
    }
    assert!(page.contains("<ul id=\"not-drawn\">"));
    let data = page_data(&page);
    let v = &data["visuals"];
    let links: Vec<&str> = v["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    let items = v["items"].as_array().unwrap();
    // The primitive, then the three good meshes of 12 triangles each, undecimated (links in
    // file order).
    let kinds: Vec<(&str, &str, u64)> = items
        .iter()
        .map(|i| {
            (
                links[i["link"].as_u64().unwrap() as usize],
                i["kind"].as_str().unwrap(),
                i["triangles"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    assert_eq!(
        kinds,
        [
            ("base", "box", 0),
            ("upper0", "mesh", 12),
            ("upper", "mesh", 12),
            ("fore_mid", "mesh", 12)
        ]
    );
    assert!(page.contains("Meshes: 36 of 36 triangles drawn"));
    // Each row carries each visual link's placement: `fore_mid`'s position is the model's.
    let fore_mid = links.iter().position(|l| *l == "fore_mid").unwrap();
    let col = data["layout"]["links"].as_u64().unwrap() as usize + 12 * fore_mid + 9;
    let rows = data["rows"].as_array().unwrap();
    let at = frame_at(&run, &urdf, "fore_mid", "0.3");
    for k in 0..3 {
        let drawn = rows[30][col + k].as_f64().unwrap();
        assert!((drawn - at[k]).abs() < 2e-6, "{drawn} vs {at:?}");
    }
    // The mesh data decodes to the file's corners, scaled by the URDF's `scale`.
    let obj = &items[3];
    let pos = base64_decode(obj["pos"].as_str().unwrap());
    let ys: Vec<f32> = pos
        .chunks(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .skip(1)
        .step_by(3)
        .collect();
    let ymax = ys.iter().fold(f32::MIN, |m, &y| m.max(y));
    assert!((ymax - 0.075).abs() < 1e-6, "0.05 m × 1.5: {ymax}");
    // `report` with the same package path writes the same page; without it, the package
    // meshes are not found (the URDF's folder and its parents hold no `meshes` package) and
    // the page is still written.
    std::fs::remove_file(run.join("report.html")).unwrap();
    let tests = crate::common::root().join("tests");
    let o = bin()
        .arg("report")
        .arg(&run)
        .arg("--package-path")
        .arg(&tests)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(run.join("report.html")).unwrap(),
        page
    );
    let o = bin()
        .arg("report")
        .arg(&run)
        .env_remove("ROS_PACKAGE_PATH")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("good/box.obj` : not found")
            || stderr(&o).contains("good/box.obj`: not found"),
        "{}",
        stderr(&o)
    );
    // ROS_PACKAGE_PATH finds them too.
    let o = bin()
        .arg("report")
        .arg(&run)
        .env("ROS_PACKAGE_PATH", &tests)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(run.join("report.html")).unwrap(),
        page
    );
    drop(tmp);
}

/// RFC 4648 base64 with padding, for the page's mesh data.
fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let mut out = Vec::new();
    for chunk in s.as_bytes().chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let n = chunk
            .iter()
            .map(|&c| if c == b'=' { 0 } else { u32::from(value(c)) })
            .fold(0u32, |n, v| n << 6 | v);
        out.extend(&n.to_be_bytes()[1..4 - pad]);
    }
    out
}

/// The RGB of pixel `(x, y)` of a PNG screenshot.
fn pixel(png: &Path, x: u32, y: u32) -> [u8; 3] {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let i = (y as usize * info.line_size) + x as usize * channels;
    [buf[i], buf[i + 1], buf[i + 2]]
}

#[test]
fn browser_draws_the_meshes_in_webgl_where_the_model_puts_them() {
    let Some(chromium) =
        chromium_or_skip("browser_draws_the_meshes_in_webgl_where_the_model_puts_them")
    else {
        return;
    };
    let (_tmp, run, urdf, _) = mesh_robot_run();
    let page = run.join("report.html");
    let data = page_data(&std::fs::read_to_string(&page).unwrap());
    let (r2, r6) = (2f64.sqrt(), 6f64.sqrt());
    // Where an orthographic fixed view draws world point p on the 640 × 480 canvas: the
    // view box (from the page's data) centred and widened to the canvas's aspect.
    let pixel_of = |view: &str, p: [f64; 3]| {
        let [x, y, z] = p;
        let (u, v) = match view {
            "xy" => (x, y),
            "xz" => (x, z),
            "yz" => (y, z),
            _ => ((-x + y) / r2, (-x - y + 2.0 * z) / r6),
        };
        let b: Vec<f64> = data["views"][view]["box"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let (cx, cy) = (b[0] + b[2] / 2.0, b[1] + b[3] / 2.0);
        let (mut hw, mut hh) = (b[2] / 2.0, b[3] / 2.0);
        if hw / hh > 640.0 / 480.0 {
            hh = hw * 480.0 / 640.0;
        } else {
            hw = hh * 640.0 / 480.0;
        }
        (
            ((u - cx) / (2.0 * hw) + 0.5) * 640.0,
            (0.5 - (v - cy) / (2.0 * hh)) * 480.0,
        )
    };
    for (t, view) in [("0.3", "xz"), ("0.45", "yz"), ("0.2", "iso"), ("0.5", "xy")] {
        let url = format!("file://{}#t={t}&view={view}", page.display());
        let o = run_limited(headless(&chromium).arg("--dump-dom").arg(&url));
        assert!(o.status.success(), "{}", stderr(&o));
        let dom = String::from_utf8(o.stdout).unwrap();
        let drawn = between(&dom, "<output id=\"ee-drawn\"", ">");
        assert_eq!(between(drawn, "data-camera=\"", "\""), view);
        assert_eq!(
            between(drawn, "data-resources=\"", "\""),
            "0",
            "no resource loaded"
        );
        // The WebGL canvas is shown, the SVG hidden, no "no WebGL" note.
        assert!(dom.contains("<canvas"), "no canvas");
        assert!(dom.contains("<p id=\"webgl-note\" hidden"));
        let ee = frame_at(&run, &urdf, "ee", t);
        let (px, py) = pixel_of(view, ee);
        let (dx, dy) = (attr(drawn, "data-px") - px, attr(drawn, "data-py") - py);
        assert!(
            dx.abs() < 2e-3 && dy.abs() < 2e-3,
            "{view}: the camera projects the end-effector {dx}, {dy} px off"
        );
    }
    // In a screenshot (iso view, t = 0.6 s): the end-effector's marker is red where the
    // model puts it, and the green OBJ box is green where the model puts `fore_mid`.
    let shot = run.join("mesh-iso.png");
    let o = run_limited(
        headless(&chromium)
            .arg("--window-size=1280,1400")
            .arg(format!("--screenshot={}", shot.display()))
            .arg(format!("file://{}#t=0.6&view=iso", page.display())),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_limited(
        headless(&chromium)
            .arg("--window-size=1280,1400")
            .arg("--dump-dom")
            .arg(format!("file://{}#t=0.6&view=iso", page.display())),
    );
    let dom = String::from_utf8(o.stdout).unwrap();
    let drawn = between(&dom, "<output id=\"ee-drawn\"", ">");
    let canvas: Vec<f64> = between(drawn, "data-canvas=\"", "\"")
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let at = |p: [f64; 3]| {
        let (x, y) = pixel_of("iso", p);
        (
            (canvas[0] + x).round() as u32,
            (canvas[1] + y).round() as u32,
        )
    };
    let (x, y) = at(frame_at(&run, &urdf, "ee", "0.6"));
    let [r, g, b] = pixel(&shot, x, y);
    assert!(
        r > 150 && g < 80 && b < 80,
        "end-effector pixel ({x}, {y}) is {r}, {g}, {b}"
    );
    let (x, y) = at(frame_at(&run, &urdf, "fore_mid", "0.6"));
    // Off the link's centre line by 3 px (the stick figure is drawn there).
    let [r, g, b] = pixel(&shot, x + 3, y + 3);
    assert!(
        g > r + 40 && g > b + 40,
        "the green box at ({x}, {y}) is {r}, {g}, {b}"
    );
    if let Some(dir) = std::env::var_os("SPACEMANIP_SCREENSHOT_DIR") {
        std::fs::copy(&shot, Path::new(&dir).join("report-meshes-iso.png")).unwrap();
    }
    // Without WebGL the page says so and keeps the SVG drawing.
    let o = run_limited(
        headless(&chromium)
            .arg("--disable-webgl")
            .arg("--disable-3d-apis")
            .arg("--dump-dom")
            .arg(format!("file://{}#t=0.6&view=iso", page.display())),
    );
    let dom = String::from_utf8(o.stdout).unwrap();
    assert!(
        dom.contains("<p id=\"webgl-note\">"),
        "no note without WebGL"
    );
    assert!(!dom.contains("<canvas"));
}

/// With on/off thrusters (issue 27) the flames go on and off: every thrust the page draws a
/// flame of is 0 or the valve's full thrust, the applied force of its row in
/// `timeseries.csv`, and both occur.
#[test]
fn on_off_thrusters_flames_are_full_or_none() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = sim(
        &config("paper.toml"),
        &out,
        &[PD_SHORT, &["--set", ON_OFF_50_HZ, "--report"]].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    let data = page_data(&page);
    let at = data["layout"]["thrust"].as_u64().unwrap() as usize;
    let rows = data["rows"].as_array().unwrap();
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let v1 = header.iter().position(|h| *h == "v1").unwrap();
    let applied: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .skip(v1)
                .take(8)
                .map(|x| x.parse().unwrap())
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), applied.len());
    let (mut on, mut off) = (0, 0);
    for (row, v) in rows.iter().zip(&applied) {
        for k in 0..8 {
            let drawn = row[at + k].as_f64().unwrap();
            assert_eq!(drawn, v[k]);
            assert!(drawn == 0.0 || drawn == 0.5, "{drawn}");
            if drawn > 0.0 {
                on += 1;
            } else {
                off += 1;
            }
        }
    }
    assert!(on > 10 && off > 10, "{on} on, {off} off");
}
