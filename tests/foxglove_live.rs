//! The live view: `robel sim --realtime --foxglove 127.0.0.1:0` serves
//! Foxglove's WebSocket protocol (the SDK's server, subprotocol
//! `foxglove.sdk.v1`); a client sees `/scan` advertised with the
//! `foxglove.LaserScan` schema, subscribes, receives binary MessageData
//! frames and decodes them: each is a scan the same run recorded, range
//! for range. robeld with `[foxglove] listen` serves its robot the same
//! way, with the controller's decisions on `/robel/decision`. A bad address
//! is refused naming the flag.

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

type Socket = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// A Foxglove WebSocket client subscribed to some topics.
struct LiveClient {
    ws: Socket,
    /// Subscription id (the topic's index in the list subscribed to) → topic.
    topics: Vec<String>,
}

impl LiveClient {
    /// Connects to `url`, waits until every one of `topics` (topic, schema
    /// name, message encoding) is advertised with its schema and encoding,
    /// and subscribes to them, subscription id i for `topics[i]`.
    async fn subscribe(url: &str, topics: &[(&str, &str, &str)]) -> Result<LiveClient, String> {
        let mut request = url.into_client_request().unwrap();
        request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, response) = tokio_tungstenite::connect_async(request).await.expect("connects");
        assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");
        let mut client = LiveClient { ws, topics: topics.iter().map(|t| t.0.to_string()).collect() };
        let mut ids = vec![None; topics.len()];
        while ids.iter().any(Option::is_none) {
            let Message::Text(text) = client.next_frame("the advertisements").await? else { continue };
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            if v["op"] != "advertise" {
                continue;
            }
            for c in v["channels"].as_array().unwrap() {
                if let Some(i) = topics.iter().position(|t| c["topic"] == t.0) {
                    let (_, schema, encoding) = topics[i];
                    assert_eq!(
                        (c["schemaName"].as_str(), c["encoding"].as_str()),
                        (Some(schema), Some(encoding)),
                        "{c}"
                    );
                    ids[i] = Some(c["id"].clone());
                }
            }
        }
        let subscriptions: Vec<_> =
            ids.iter().enumerate().map(|(i, id)| serde_json::json!({"id": i, "channelId": id})).collect();
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
        client.ws.send(Message::Text(sub.to_string().into())).await.unwrap();
        Ok(client)
    }

    /// The next frame; a server's error status (a refused subscription) fails.
    async fn next_frame(&mut self, waiting_for: &str) -> Result<Message, String> {
        let msg = tokio::time::timeout(Duration::from_secs(20), self.ws.next())
            .await
            .map_err(|_| format!("no message within 20 s while waiting for {waiting_for}"))?;
        let frame = msg.ok_or_else(|| format!("the stream ended while waiting for {waiting_for}"))?;
        let frame = frame.map_err(|e| format!("a bad frame while waiting for {waiting_for}: {e}"))?;
        if let Message::Text(text) = &frame {
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            if v["op"] == "status" && v["level"] != 0 {
                return Err(format!("the server says {v} while waiting for {waiting_for}"));
            }
        }
        Ok(frame)
    }

    /// The next message on a subscribed topic: (topic, payload).
    async fn next_message(&mut self, waiting_for: &str) -> Result<(String, Vec<u8>), String> {
        loop {
            if let Message::Binary(b) = self.next_frame(waiting_for).await? {
                // MessageData: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
                assert_eq!(b[0], 1, "MessageData");
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap()) as usize;
                return Ok((self.topics[id].clone(), b[13..].to_vec()));
            }
        }
    }
}

const SCAN: (&str, &str, &str) = ("/scan", "foxglove.LaserScan", "protobuf");
const DECISION: (&str, &str, &str) = ("/robel/decision", "robel.Decision", "json");

/// The first `wanted` scans a client received from `url`.
async fn receive_scans(url: &str, wanted: usize) -> Result<Vec<FoxScan>, String> {
    let mut client = LiveClient::subscribe(url, &[SCAN]).await?;
    let mut scans = Vec::new();
    while scans.len() < wanted {
        let (_, data) = client.next_message(&format!("scan {}", scans.len() + 1)).await?;
        scans.push(FoxScan::decode(data.as_slice()).expect("a foxglove.LaserScan"));
    }
    Ok(scans)
}

/// `robel sim --realtime --foxglove` recording to `file`, and the first
/// three scans a client received from it; why not, with robel sim's stderr.
fn live_sim(file: &std::path::Path) -> Result<(Killed, Vec<FoxScan>), String> {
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
    match rt.block_on(receive_scans(&url, 3)) {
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
    let (mut child, scans) = live_sim(&file).unwrap_or_else(|e| panic!("{e}"));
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
    for fox in &scans {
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
    let rt = tokio::runtime::Runtime::new().unwrap();
    let fail = |e: String| -> ! { panic!("{e}; robeld:\n{}", robeld.log()) };
    // Subscribed before the navigation starts, so its first decision is seen.
    let mut live = rt.block_on(LiveClient::subscribe(&url, &[SCAN, DECISION])).unwrap_or_else(|e| fail(e));
    let mut c = daemon::client(&socket);
    let target = daemon::free_point_near(&mut c, 12.0, 0.6);
    let r = c.request(serde_json::json!({"cmd": "navigate", "target": target})).unwrap();
    assert_eq!(r["ok"], true, "{r}");
    let status = c.request(serde_json::json!({"cmd": "status"})).unwrap();
    let modalities = status["status"]["robot"]["modalities"].as_array().cloned().unwrap_or_default();
    assert!(!modalities.is_empty(), "{status}");
    let (mut scans, mut decision) = (0, None);
    while scans == 0 || decision.is_none() {
        let (topic, data) = rt
            .block_on(live.next_message(&format!("a scan and a decision ({scans} scans so far)")))
            .unwrap_or_else(|e| fail(e));
        if topic == SCAN.0 {
            let fox = FoxScan::decode(data.as_slice()).expect("a foxglove.LaserScan");
            assert_eq!((fox.frame_id.as_str(), fox.ranges.len()), ("base_link", robel::data::LASER_BEAMS));
            assert!(fox.ranges.iter().any(|r| r.is_finite() && *r > 0.0), "some beam sees a wall");
            scans += 1;
        } else {
            decision = Some(serde_json::from_slice::<serde_json::Value>(&data).expect("a decision is JSON"));
        }
    }
    // The navigation's first choice: π's decision in the start's control state.
    let d = decision.unwrap();
    assert_eq!(d["choice"]["made_by"], "decision", "{d}");
    assert_eq!(d["state"], d["choice"]["state"], "{d}");
    let modality = d["modality"].as_str().unwrap();
    assert_eq!(modality, d["choice"]["modality"], "{d}");
    assert!(modalities.iter().any(|m| m == modality), "{modality} not in {modalities:?}");
    assert!(d["choice"]["reason"]["kind"].is_string(), "{d}");
    assert!(d["t_s"].as_f64().is_some_and(|t| t >= 0.0), "{d}");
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
