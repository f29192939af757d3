//! `sim --report`, `report` and `animate`, and the report in a real browser (headless
//! Chromium): the drawn end-effector must be where `timeseries.csv` puts it.

use std::path::{Path, PathBuf};
use std::process::Command;

use spacemanip_model::{Model, Params, Vec6};

use crate::common::{bin, config, sim, stderr};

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
    let scenario = dir.path().join("ff.toml");
    std::fs::write(&scenario, toml).unwrap();
    let out = dir.path().join("run");
    let o = sim(&scenario, &out, &["--report"]);
    assert!(o.status.success(), "{}", stderr(&o));
    (dir, out)
}

/// The end-effector's world position at the recorded `t`, from `spacemanip model --urdf`
/// (the model, not the report's drawing code).
fn robot_ee_at(run: &Path, t: &str) -> [f64; 3] {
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
        .arg(crate::common::root().join("configs/robots/freeflyer_arm3.urdf"))
        .args([
            "--root",
            "free-flyer",
            "--q",
            &q,
            "--v",
            "0,0,0,0,0,0,0,0,0",
        ])
        .args(["--frame", "ee"])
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
