//! `report.html` from a real run, opened in headless Chromium (Debian's `chromium`; `.ci/run`
//! installs it): the page loads without console errors or uncaught exceptions, every image it
//! references loads in the browser, exists on disk, decodes and is not a single colour, and the
//! photo table sorts when a heading is clicked. The run: the demo vase's photos and scan, with
//! cameras whose SfM points are scan vertices in another frame (a known similarity), so SICP
//! with its coarse search runs and the registration figures are drawn; one extra photo has no
//! camera. Under CI=true a missing chromium fails the test; elsewhere it is skipped with a note.
//! `PF_KEEP_REPORT=DIR` copies the run's outputs to DIR, to look at the page.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use photofuse::camera::{CameraSet, SfmPoints};
use photofuse::pipeline::demo::{DemoSpec, write_demo_inputs};
use photofuse::synthetic::Rng;
use photofuse::transform::Similarity;
use serde_json::{Value, json};

mod common;
use common::{photofuse, s};

fn chromium_or_skip(test: &str) -> Option<PathBuf> {
    let found = ["chromium", "chromium-browser"].iter().find_map(|name| {
        std::env::var_os("PATH")?.to_str()?.split(':').map(|d| Path::new(d).join(name)).find(|p| p.is_file())
    });
    if found.is_none() {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("{test}: Debian's chromium is required under CI=true (.ci/run installs it)");
        }
        eprintln!("skipping {test}: chromium is not installed (apt-get install chromium runs it)");
    }
    found
}

/// The run's inputs and outputs: returns the output folder.
fn real_run(dir: &Path) -> PathBuf {
    let spec = DemoSpec { photos: 6, width: 320, height: 240, ..Default::default() };
    let inputs = write_demo_inputs(&dir.join("input"), &spec).unwrap();
    // SfM's frame: the scan's under a known similarity; its points are scan vertices seen by
    // the cameras, with noise, and their tracks name the cameras they project into.
    let mut rng = Rng::new(7);
    let scan_from_sfm = Similarity::new(3.5, rng.rotation(), Vector3::new(0.4, -1.2, 2.0));
    let sfm_from_scan = scan_from_sfm.inverse();
    let points = &inputs.scene.points;
    let (mut cloud, mut tracks) = (Vec::new(), Vec::new());
    for i in (0..points.len()).step_by(points.len() / 4000) {
        let p = points[i];
        let n = inputs.scene.normals[i];
        let track: Vec<(u32, [f64; 2])> = inputs
            .cameras
            .iter()
            .enumerate()
            .filter_map(|(k, c)| {
                let centre = c.centre();
                let facing = (0..3).map(|a| n[a] as f64 * (centre[a] - p[a])).sum::<f64>() > 0.0;
                let px = c.project(p)?;
                let inside = px[0] >= 0.0 && px[1] >= 0.0 && px[0] < c.width as f64 && px[1] < c.height as f64;
                (facing && inside).then_some((k as u32, px))
            })
            .collect();
        let noisy = [0, 1, 2].map(|a| p[a] + 0.002 * rng.normal());
        cloud.push(noisy);
        tracks.push(track);
    }
    let in_scan_frame = CameraSet {
        cameras: inputs.cameras.clone(),
        points: Some(SfmPoints { cloud: photofuse::PointCloud::from_points(cloud), tracks }),
    };
    let model = dir.join("model");
    photofuse::io::cameras::write_camera_set(&model, &in_scan_frame.transformed(&sfm_from_scan)).unwrap();
    // A photo SfM "did not register": in the folder, without a camera.
    let first = &inputs.cameras[0].name;
    std::fs::copy(inputs.photos.join(first), inputs.photos.join("zz_unregistered.png")).unwrap();
    std::fs::copy(inputs.masks.join(first), inputs.masks.join("zz_unregistered.png")).unwrap();

    let out = dir.join("result");
    let (ok, _, stderr) = photofuse(&[
        "run",
        "--quiet",
        "--images",
        s(&inputs.photos),
        "--masks",
        s(&inputs.masks),
        "--scan",
        s(&inputs.scan),
        "--cameras",
        s(&model),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{stderr}");
    out
}

/// The `src` of every `<img>` in the page, in order.
fn image_sources(html: &str) -> Vec<String> {
    html.match_indices("<img ")
        .filter_map(|(i, _)| {
            let tag = &html[i..i + html[i..].find('>')?];
            let start = tag.find("src=\"")? + 5;
            Some(tag[start..start + tag[start..].find('"')?].replace("&amp;", "&"))
        })
        .collect()
}

/// Chromium driven over the DevTools protocol on a pipe (`--remote-debugging-pipe`: commands on
/// its fd 3, replies and events on its fd 4, each message ended by a NUL byte).
struct Browser {
    child: Child,
    commands: std::io::PipeWriter,
    messages: mpsc::Receiver<Value>,
    next_id: u64,
    /// Events seen while waiting for replies.
    events: Vec<Value>,
}

impl Browser {
    fn start(exe: &Path, profile: &Path) -> Browser {
        use std::os::fd::AsRawFd;
        use std::os::unix::process::CommandExt;
        let (cmd_read, commands) = std::io::pipe().unwrap();
        let (replies, reply_write) = std::io::pipe().unwrap();
        let (r, w) = (cmd_read.as_raw_fd(), reply_write.as_raw_fd());
        let mut command = Command::new(exe);
        command
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--remote-debugging-pipe",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(profile.join("chromium.log")).map(Stdio::from).unwrap_or(Stdio::null()));
        // SAFETY: only async-signal-safe fcntl/dup2 calls between fork and exec. The ends are
        // first copied above 9 (a pipe end may itself be fd 3 or 4); dup2 onto 3 and 4 then
        // clears close-on-exec there.
        unsafe {
            command.pre_exec(move || {
                let (r, w) = (libc::fcntl(r, libc::F_DUPFD, 10), libc::fcntl(w, libc::F_DUPFD, 10));
                if r < 0 || w < 0 || libc::dup2(r, 3) < 0 || libc::dup2(w, 4) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = command.spawn().expect("start chromium");
        drop((cmd_read, reply_write));
        let (tx, messages) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(replies);
            let mut buf = Vec::new();
            while reader.read_until(0, &mut buf).map(|n| n > 0).unwrap_or(false) {
                buf.pop_if(|b| *b == 0);
                if let Ok(v) = serde_json::from_slice::<Value>(&buf)
                    && tx.send(v).is_err()
                {
                    break;
                }
                buf.clear();
            }
        });
        Browser { child, commands, messages, next_id: 0, events: Vec::new() }
    }

    fn next(&mut self, deadline: Instant) -> Value {
        let left = deadline.saturating_duration_since(Instant::now());
        self.messages.recv_timeout(left).expect("chromium answered in time")
    }

    /// Sends `method` (to `session` if given) and waits for its result.
    fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(sid) = session {
            msg["sessionId"] = json!(sid);
        }
        let mut bytes = serde_json::to_vec(&msg).unwrap();
        bytes.push(0);
        self.commands.write_all(&bytes).unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let v = self.next(deadline);
            if v["id"] == json!(id) {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
            self.events.push(v);
        }
    }

    /// Waits for the event `method`, keeping every event seen.
    fn wait_for(&mut self, method: &str) {
        let deadline = Instant::now() + Duration::from_secs(60);
        if self.events.iter().any(|e| e["method"] == method) {
            return;
        }
        loop {
            let v = self.next(deadline);
            let done = v["method"] == method;
            self.events.push(v);
            if done {
                return;
            }
        }
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The console errors, uncaught exceptions and failed loads among `events`.
fn page_errors(events: &[Value]) -> Vec<String> {
    events
        .iter()
        .filter_map(|e| {
            let p = &e["params"];
            match e["method"].as_str()? {
                "Runtime.consoleAPICalled" if matches!(p["type"].as_str(), Some("error" | "assert")) => {
                    Some(format!("console.{}: {}", p["type"], p["args"]))
                }
                "Runtime.exceptionThrown" => Some(format!("uncaught: {}", p["exceptionDetails"])),
                "Log.entryAdded" if p["entry"]["level"] == "error" => Some(format!("log: {}", p["entry"])),
                _ => None,
            }
        })
        .collect()
}

#[test]
fn the_report_of_a_real_run_loads_in_chromium_with_every_image() {
    let Some(chromium) = chromium_or_skip("the_report_of_a_real_run_loads_in_chromium_with_every_image") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = real_run(dir.path());
    let report = out.join("report.html");
    let html = std::fs::read_to_string(&report).unwrap();

    // On disk: every image exists, decodes, and is not one colour.
    let sources = image_sources(&html);
    for want in ["report/registration_distances.png", "report/coarse_candidates.png", "report/sicp_iterations.png"] {
        assert!(sources.iter().any(|s| s == want), "{want} is not in the page: {sources:?}");
    }
    let thumbs = sources.iter().filter(|s| s.starts_with("report/thumbs/")).count();
    assert_eq!(thumbs, 7, "one thumbnail a photo of the folder (6 with cameras, 1 without)");
    for src in &sources {
        let img = image::open(out.join(src)).unwrap_or_else(|e| panic!("{src}: {e}")).to_rgb8();
        let first = img.get_pixel(0, 0);
        assert!(img.pixels().any(|p| p != first), "{src} is a single colour");
    }
    assert!(html.contains("no camera: SfM did not register it"), "the extra photo's row says why");

    // In the browser.
    let profile = tempfile::tempdir().unwrap();
    let mut b = Browser::start(&chromium, profile.path());
    let target = b.call(None, "Target.createTarget", json!({ "url": "about:blank" }));
    let attached = b.call(None, "Target.attachToTarget", json!({ "targetId": target["targetId"], "flatten": true }));
    let session = attached["sessionId"].as_str().expect("a session").to_string();
    let sid = Some(session.as_str());
    for domain in ["Runtime.enable", "Log.enable", "Page.enable"] {
        b.call(sid, domain, json!({}));
    }
    let url = format!("file://{}", report.canonicalize().unwrap().display());
    b.call(sid, "Page.navigate", json!({ "url": url }));
    b.wait_for("Page.loadEventFired");
    let eval = |b: &mut Browser, expr: &str| -> Value {
        let r = b.call(sid, "Runtime.evaluate", json!({ "expression": expr, "returnByValue": true }));
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    };
    let images = eval(
        &mut b,
        "Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth, i.naturalHeight])",
    );
    let images = images.as_array().expect("a list").clone();
    assert_eq!(images.len(), sources.len(), "{images:?}");
    for i in &images {
        assert!(i[1] == json!(true) && i[2].as_u64() > Some(0) && i[3].as_u64() > Some(0), "not loaded: {i}");
    }
    // The photo table sorts: by name descending after two clicks on its heading.
    let names = "Array.from(document.querySelectorAll('table.photos tbody tr')).map(r => r.cells[1].textContent)";
    let before: Vec<String> = serde_json::from_value(eval(&mut b, names)).unwrap();
    eval(&mut b, "var h = document.querySelectorAll('table.photos thead th')[1]; h.click(); h.click(); true");
    let after: Vec<String> = serde_json::from_value(eval(&mut b, names)).unwrap();
    let mut want = before.clone();
    want.sort_by(|a, b| b.cmp(a));
    assert_eq!(after, want, "sorted by name, descending");
    assert_eq!(before.len(), 7);

    let errors = page_errors(&b.events);
    assert!(errors.is_empty(), "the page reported errors: {errors:#?}");

    // The same checks see a broken page: a missing image, a console error, an exception.
    let broken = dir.path().join("broken.html");
    std::fs::write(
        &broken,
        "<html><body><img src=\"missing.png\"><script>console.error('e'); x();</script></body></html>",
    )
    .unwrap();
    b.events.clear();
    b.call(sid, "Page.navigate", json!({ "url": format!("file://{}", broken.canonicalize().unwrap().display()) }));
    b.wait_for("Page.loadEventFired");
    let images = eval(&mut b, "Array.from(document.images).map(i => i.naturalWidth)");
    assert_eq!(images, json!([0]));
    let errors = page_errors(&b.events);
    assert!(errors.iter().any(|e| e.starts_with("console.")), "{errors:?}");
    assert!(errors.iter().any(|e| e.starts_with("uncaught")), "{errors:?}");
    assert!(errors.iter().any(|e| e.starts_with("log")), "the failed load: {errors:?}");
    if let Some(keep) = std::env::var_os("PF_KEEP_REPORT") {
        let _ = std::process::Command::new("cp").arg("-a").arg(&out).arg(keep).status();
    }
}
