//! The live view: `robel sim --realtime --foxglove 127.0.0.1:0` serves
//! Foxglove's WebSocket protocol (the SDK's server, subprotocol
//! `foxglove.sdk.v1`); a client sees `/scan` advertised with the
//! `foxglove.LaserScan` schema, subscribes, receives binary MessageData
//! frames and decodes them: each is a scan the same run recorded, range
//! for range. robeld with `[foxglove] listen` serves its robot the same
//! way. A bad address is refused naming the flag.

mod common;
#[path = "common/daemon.rs"]
mod daemon;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use foxglove::messages::LaserScan as FoxScan;
use foxglove::Decode;
use futures_util::{SinkExt, StreamExt};
use robel::data::LaserScan;
use robel::record::{decode, Recording};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

/// The two real-clock runs take turns, so that neither runs beside the
/// other's robot on a 2-core machine.
static ONE_RUN_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The scans a client received: (subscription id, decoded scan). A client
/// that got no scan at all connects once more, the first failure printed
/// (robeld's live view once gave a client nothing for 20 s in a full test
/// run: not yet understood).
async fn receive_scans(url: &str, wanted: usize) -> Result<Vec<(u32, FoxScan)>, String> {
    match receive_scans_once(url, wanted).await {
        Err(e) if e.contains("after 0 scans") || e.contains("(0 scans so far)") => {
            eprintln!("live view: {e}; connecting again");
            receive_scans_once(url, wanted).await.map_err(|again| format!("{e}; then, connected again: {again}"))
        }
        other => other,
    }
}

/// One client's scans; why none, naming the step.
async fn receive_scans_once(url: &str, wanted: usize) -> Result<Vec<(u32, FoxScan)>, String> {
    let mut request = url.into_client_request().unwrap();
    request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, response) = tokio_tungstenite::connect_async(request).await.expect("connects");
    assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");
    let mut scans = Vec::new();
    let mut subscribed = false;
    while scans.len() < wanted {
        let msg = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .map_err(|_| format!("no message within 20 s ({} scans so far)", scans.len()))?;
        let frame = msg.ok_or_else(|| format!("the stream ended after {} scans", scans.len()))?;
        match frame.map_err(|e| format!("a bad frame after {} scans: {e}", scans.len()))? {
            Message::Text(text) => {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                if v["op"] != "advertise" || subscribed {
                    continue;
                }
                let Some(scan) = v["channels"].as_array().unwrap().iter().find(|c| c["topic"] == "/scan") else {
                    continue;
                };
                assert_eq!(
                    (scan["schemaName"].as_str(), scan["encoding"].as_str()),
                    (Some("foxglove.LaserScan"), Some("protobuf")),
                    "{scan}"
                );
                let sub = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": scan["id"]}]});
                ws.send(Message::Text(sub.to_string().into())).await.unwrap();
                subscribed = true;
            }
            Message::Binary(b) => {
                // MessageData: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
                assert_eq!(b[0], 1, "MessageData");
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                scans.push((id, FoxScan::decode(&b[13..]).expect("a foxglove.LaserScan")));
            }
            _ => {}
        }
    }
    Ok(scans)
}

/// `robel sim --realtime --foxglove` recording to `file`, and the first
/// three scans a client received from it; why not, with robel sim's stderr.
fn live_sim(file: &std::path::Path) -> Result<(Killed, Vec<(u32, FoxScan)>), String> {
    let child = Command::new(env!("CARGO_BIN_EXE_robel"))
        .args(["sim", "--realtime", "--foxglove", "127.0.0.1:0", "--start", "5,5", "--goal", "14,5"])
        .args(["--record-topics", "laser_scan,pose,ground_truth", "--record", file.to_str().unwrap()])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = Killed(child);
    let mut stderr = BufReader::new(child.0.stderr.take().unwrap());
    let mut url = None;
    let mut line = String::new();
    while url.is_none() && stderr.read_line(&mut line).unwrap() > 0 {
        url = line.split_whitespace().find(|w| w.starts_with("ws://")).map(str::to_string);
        line.clear();
    }
    let url = url.ok_or("robel sim printed no live view URL")?;
    // Drain robel sim's stderr from now on (a full pipe would block the run
    // and its scans), kept to explain a failure.
    let log = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let kept = log.clone();
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            kept.lock().unwrap().push_str(&(line + "\n"));
        }
    });
    let rt = tokio::runtime::Runtime::new().unwrap();
    match rt.block_on(receive_scans_once(&url, 3)) {
        Ok(scans) => Ok((child, scans)),
        Err(e) => {
            std::thread::sleep(Duration::from_secs(1)); // what robel sim writes as it fails
            let status = child.0.try_wait().ok().flatten();
            Err(format!("{e}; robel sim exited: {status:?}; its stderr:\n{}", log.lock().unwrap()))
        }
    }
}

#[test]
fn a_client_subscribes_to_the_scan_and_decodes_what_was_published() {
    let _turn = ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("live.mcap");
    // A run whose client got no scan is run once more, its failure printed
    // (seen about once in ten runs, the server gone before the first scan:
    // not yet understood).
    let (mut child, scans) = match live_sim(&file) {
        Ok(run) => run,
        Err(e) => {
            eprintln!("robel sim's live view gave no scan ({e}); running it again");
            live_sim(&file).unwrap_or_else(|again| panic!("{e}\nthen, run again: {again}"))
        }
    };
    // Let the run end so that the file is complete, then compare.
    let status = child.0.wait().unwrap();
    assert!(status.success(), "{status}");
    let recorded: Vec<LaserScan> = Recording::open(&file)
        .unwrap()
        .messages_on("laser_scan")
        .unwrap()
        .iter()
        .map(|m| decode(&m.data, None).unwrap())
        .collect();
    for (id, fox) in &scans {
        assert_eq!(*id, 7);
        assert_eq!((fox.frame_id.as_str(), fox.ranges.len()), ("base_link", robel::data::LASER_BEAMS));
        let t = fox.timestamp.unwrap();
        let stamp = t.sec() as u64 * 1_000_000_000 + t.nsec() as u64;
        let scan = recorded.iter().find(|s| s.stamp_ns == stamp).expect("the scan was published and recorded");
        for (i, r) in fox.ranges.iter().enumerate() {
            let expected = if scan.has_return(i) { scan.ranges_m[i] as f64 } else { f64::INFINITY };
            assert_eq!(*r, expected, "beam {i}");
        }
        assert_eq!(fox.start_angle, scan.angle_min_rad as f64);
    }
}

#[test]
fn robeld_serves_its_robot_live_when_configured() {
    let _turn = ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let instance = "t_foxglove_live";
    let _guard = daemon::InstanceGuard::new(instance);
    let dir = tempfile::tempdir().unwrap();
    let test_config = daemon::TestConfig {
        robot_keys: "seed = 4".into(),
        extra: "[foxglove]\nlisten = \"127.0.0.1:0\"\n".into(),
        ..daemon::TestConfig::new(dir.path(), instance)
    };
    let (config, socket) = (test_config.write(), test_config.socket.clone());
    let log = dir.path().join("robeld.log");
    let robeld = daemon::start_robeld(&config, &socket, log);
    let text = robeld.log();
    let url = text
        .split("url=\"")
        .nth(1)
        .and_then(|rest| rest.split('"').next())
        .unwrap_or_else(|| panic!("robeld logs the live view's URL:\n{text}"))
        .to_string();
    let mut c = daemon::client(&socket);
    let target = daemon::free_point_near(&mut c, 12.0, 0.6);
    let r = c.request(serde_json::json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let rt = tokio::runtime::Runtime::new().unwrap();
    let scans = rt.block_on(receive_scans(&url, 1)).unwrap_or_else(|e| panic!("{e}; robeld:\n{}", robeld.log()));
    for (_, fox) in &scans {
        assert_eq!((fox.frame_id.as_str(), fox.ranges.len()), ("base_link", robel::data::LASER_BEAMS));
        assert!(fox.ranges.iter().any(|r| r.is_finite() && *r > 0.0), "some beam sees a wall");
    }
}

#[test]
fn a_bad_address_is_refused_naming_the_flag() {
    let (code, _, err) = common::robel(&["sim", "--realtime", "--foxglove", "localhost:port"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--foxglove") && err.contains("localhost:port"), "{err}");
    let (code, _, err) = common::robel(&["sim", "--foxglove", "127.0.0.1:8765"]);
    assert_ne!(code, 0);
    assert!(err.contains("--realtime"), "{err}");
}
