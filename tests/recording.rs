//! Recording: `robel sim --record` writes an MCAP file every record of
//! which reads back (checked by CRC); the same seed records the same file;
//! a recorded run replayed through the bus and recorded again gives the
//! same message sequence; bad files are refused naming the offset; files
//! of other tools (lz4, uncompressed) read; the official Python `mcap`
//! package reads a recording and finds Foxglove's well-known schemas.

mod common;
use common::robel;

use std::path::Path;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

use robel::bus::{Bus, PrefixGuard};
use robel::record::{all_topics, decode, Message, Recorder, Recording, Replayer};

fn record_sim(path: &Path, seed: &str) {
    let (code, out, err) = robel(&["sim", "--seed", seed, "--record", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{out} {err}");
    assert!(err.contains("recorded") && err.contains("message(s)"), "{err}");
}

#[test]
fn a_recorded_sim_run_is_complete_and_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    record_sim(&a, "2");
    record_sim(&b, "2");
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "same seed, same bytes");
    let rec = Recording::open(&a).unwrap();
    let robel_channels: Vec<_> = rec.channels.values().filter(|c| !c.topic.starts_with('/')).collect();
    assert_eq!(robel_channels.len(), all_topics().len());
    assert!(robel_channels.iter().all(|c| c.message_encoding == "json" && c.schema_encoding == "jsonschema"));
    // Foxglove's drawings beside them, protobuf with the well-known schemas.
    let wk: BTreeMap<&str, &str> = rec
        .channels
        .values()
        .filter(|c| c.topic.starts_with('/'))
        .map(|c| (c.topic.as_str(), c.schema_name.as_str()))
        .collect();
    for (t, s) in [
        ("/scan", "foxglove.LaserScan"),
        ("/tf", "foxglove.FrameTransform"),
        ("/pose", "foxglove.PoseInFrame"),
        ("/pose_true", "foxglove.PoseInFrame"),
        ("/plan", "foxglove.SceneUpdate"),
        ("/band", "foxglove.SceneUpdate"),
        ("/goal", "foxglove.SceneUpdate"),
        ("/map", "foxglove.SceneUpdate"),
    ] {
        assert_eq!(wk.get(t), Some(&s), "{wk:?}");
    }
    let topics = rec.topics();
    for t in ["laser_scan", "pose", "odo_pose", "speed_ref", "motion", "ground_truth", "goal", "waypoints", "band"] {
        assert!(topics[t] > 0, "{t}: {topics:?}");
    }
    assert_eq!(rec.other_topics()["/scan"], topics["laser_scan"], "one drawing per scan");
    assert_eq!(rec.other_topics()["/robel/actors"], 1, "the actors' statistics at the end");
    assert!(rec.other_topics()["/robel/events"] >= 2, "the modality chosen, the goal reached");
    let all: Vec<Message> = rec.messages().unwrap().map(|m| m.unwrap()).collect();
    // Per topic: sequence numbers count up from 0, publish stamps never go back, log time >= stamp.
    for ch in rec.channels.values() {
        let ms: Vec<_> = all.iter().filter(|m| m.channel_id == ch.id).collect();
        for (i, m) in ms.iter().enumerate() {
            assert_eq!(m.sequence, i as u32, "{}", ch.topic);
            assert!(m.log_time >= m.publish_time, "{}: logged before published", ch.topic);
        }
        if ch.topic != "/tf" {
            assert!(ms.windows(2).all(|w| w[0].publish_time <= w[1].publish_time), "{}", ch.topic);
        }
    }
    assert!(all.windows(2).all(|w| w[0].log_time <= w[1].log_time), "file order is log-time order");
    // The events are logged when they happen: the first switch at the start, the arrival at the end.
    let events_channel = rec.channels.values().find(|c| c.topic == "/robel/events").unwrap().id;
    let events: Vec<&Message> = all.iter().filter(|m| m.channel_id == events_channel).collect();
    let first: serde_json::Value = serde_json::from_slice(&events[0].data).unwrap();
    let last: serde_json::Value = serde_json::from_slice(&events[events.len() - 1].data).unwrap();
    assert_eq!((first["kind"].as_str(), last["kind"].as_str()), (Some("switch"), Some("reached")), "{first} {last}");
    let (begun, ended) = (all[0].log_time, all[all.len() - 1].log_time);
    assert!(events[0].log_time < begun + 1_000_000_000, "the first switch logged within 1 s of the start");
    let arrival_ns = begun + (last["t_s"].as_f64().unwrap() * 1e9) as u64;
    assert!(events[events.len() - 1].log_time.abs_diff(arrival_ns) < 1_000_000_000 && ended >= arrival_ns);
    let run = rec.run_metadata().unwrap();
    assert_eq!((run["seed"].as_str(), run["modality"].as_str(), run["clock"].as_str()), ("2", "M1", "virtual"));
}

#[test]
fn a_replayed_recording_recorded_again_is_the_same_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let original = dir.path().join("run.mcap");
    record_sim(&original, "4");
    let rec = Recording::open(&original).unwrap();

    let prefix = format!("robel_recrt_{}_", std::process::id());
    let _guard = PrefixGuard(prefix.clone());
    let bus = Bus::open("replayed", &prefix).unwrap();
    let again = dir.path().join("again.mcap");
    let mut recorder = Recorder::create(&again, &bus, &all_topics(), &Default::default()).unwrap();
    // Publish one message at a time and drain it at once, so nothing is lost to the
    // 2-sample subscriber buffers; the log time is the original's.
    let replayer = Replayer::new(&bus, &rec, &[], &Default::default()).unwrap();
    let ordered: Vec<Message> = rec.messages().unwrap().map(|m| m.unwrap()).filter(|m| replayer.replays(m)).collect();
    for m in &ordered {
        assert!(replayer.publish(m, None).unwrap());
        assert_eq!(recorder.poll(m.log_time).unwrap(), 1);
    }
    recorder.finish().unwrap();
    let back = Recording::open(&again).unwrap();
    let back_messages: Vec<Message> =
        back.messages().unwrap().map(|m| m.unwrap()).filter(|m| !back.topic_of(m).starts_with('/')).collect();
    assert_eq!(back_messages.len(), ordered.len());
    for (a, b) in ordered.iter().zip(&back_messages) {
        assert_eq!(rec.topic_of(a), back.topic_of(b));
        assert_eq!((a.sequence, a.log_time, a.publish_time), (b.sequence, b.log_time, b.publish_time));
        assert_eq!(a.data, b.data, "the JSON, hence every field, is identical");
    }
}

#[test]
fn the_whole_recording_replays_at_full_speed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    record_sim(&path, "5");
    let (code, out, err) = robel(&[
        "replay",
        path.to_str().unwrap(),
        "--fast",
        "--instance",
        "rt",
        "--prefix",
        &format!("robel_rp_{}_", std::process::id()),
    ]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let rec = Recording::open(&path).unwrap();
    assert_eq!(summary["messages"], rec.robel_messages());
    let _ = robel::bus::remove_unused_prefix(&format!("robel_rp_{}_", std::process::id()));
}

#[test]
fn bad_files_are_refused_naming_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    record_sim(&path, "6");
    let bytes = std::fs::read(&path).unwrap();
    // An uncompressed file, so that a flipped byte of a message reaches the chunk CRC check.
    let plain = {
        let mut w = mcap::WriteOptions::new().compression(None).create(std::io::Cursor::new(Vec::new())).unwrap();
        let s = w.add_schema("robel.SpeedRef", "jsonschema", b"{}").unwrap();
        let c = w.add_channel(s, "speed_ref", "json", &Default::default()).unwrap();
        let header = mcap::records::MessageHeader { channel_id: c, sequence: 0, log_time: 5, publish_time: 5 };
        w.write_to_known_channel(&header, br#"{"stamp_ns": 5, "v_mps": 0.5, "omega_radps": 0}"#).unwrap();
        w.finish().unwrap();
        w.into_inner().into_inner()
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("cut.mcap", bytes[..bytes.len() / 3].to_vec(), "truncated"),
        ("junk.mcap", b"{\"not\": \"mcap\"}".to_vec(), "offset 0: not an MCAP file"),
        (
            "flip.mcap",
            {
                let mut b = plain.clone();
                let at = b.windows(9).position(|w| w == b"\"stamp_ns").unwrap();
                b[at + 1] = b'S';
                b
            },
            "chunk CRC mismatch",
        ),
    ];
    for (name, data, expected) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, data).unwrap();
        let (code, _, err) = robel(&["replay", p.to_str().unwrap(), "--info"]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(name) && err.contains("offset") && err.contains(expected), "{name}: {err}");
    }
    // A byte flipped inside a compressed chunk: refused, naming where.
    let mut b = bytes.clone();
    let mid = b.len() / 2;
    b[mid] ^= 0x55;
    let p = dir.path().join("zflip.mcap");
    std::fs::write(&p, b).unwrap();
    let e = Recording::open(&p).unwrap_err().to_string();
    assert!(e.contains("zflip.mcap") && e.contains("offset"), "{e}");
    // A well-formed file whose message does not decode names the message and the field.
    let p = dir.path().join("field.mcap");
    let mut w = mcap::Writer::new(std::fs::File::create(&p).unwrap()).unwrap();
    let s = w.add_schema("robel.SpeedRef", "jsonschema", b"{}").unwrap();
    let c = w.add_channel(s, "speed_ref", "json", &Default::default()).unwrap();
    let header = mcap::records::MessageHeader { channel_id: c, sequence: 0, log_time: 5, publish_time: 5 };
    w.write_to_known_channel(&header, br#"{"stamp_ns": 5, "v_mps": "fast", "omega_radps": 0}"#).unwrap();
    w.finish().unwrap();
    drop(w);
    let e = Recording::open(&p).unwrap_err().to_string();
    assert!(
        e.contains("field.mcap")
            && e.contains("speed_ref")
            && e.contains("v_mps: invalid value: string \"fast\", expected a number"),
        "{e}"
    );
}

/// Another tool's file: lz4 chunks, a topic robel does not know, robel's topic among them.
#[test]
fn files_of_other_tools_read_compressed_and_foreign_topics_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("other.mcap");
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .library("another tool")
        .create(std::io::BufWriter::new(std::fs::File::create(&p).unwrap()))
        .unwrap();
    let s = w.add_schema("robel.SpeedRef", "jsonschema", b"{}").unwrap();
    let speed = w.add_channel(s, "speed_ref", "json", &Default::default()).unwrap();
    let other = w.add_channel(0, "/diagnostics", "json", &Default::default()).unwrap();
    for i in 0..100u64 {
        let t = i * 10_000_000;
        let text = format!(r#"{{"stamp_ns": {t}, "v_mps": {}, "omega_radps": 0}}"#, i as f64 / 100.0);
        let h = mcap::records::MessageHeader { channel_id: speed, sequence: i as u32, log_time: t, publish_time: t };
        w.write_to_known_channel(&h, text.as_bytes()).unwrap();
        let h = mcap::records::MessageHeader { channel_id: other, ..h };
        w.write_to_known_channel(&h, br#"{"level": 0}"#).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    let rec = Recording::open(&p).unwrap();
    assert_eq!((rec.library.as_str(), rec.message_count), ("another tool", 200));
    assert_eq!(rec.topics(), BTreeMap::from([("speed_ref".to_string(), 100)]));
    assert_eq!(rec.other_topics(), BTreeMap::from([("/diagnostics".to_string(), 100)]));
    let speeds: Vec<robel::data::SpeedRef> =
        rec.messages_on("speed_ref").unwrap().iter().map(|m| decode(&m.data, None).unwrap()).collect();
    assert_eq!((speeds.len(), speeds[99].v_mps), (100, 0.99));
}

/// The Python bin folder of a venv with the `mcap` package, or `None` (with a message).
fn python_bin(test: &str) -> Option<PathBuf> {
    match std::env::var_os("ROBEL_TEST_PYTHON_BIN").filter(|v| !v.is_empty()) {
        Some(dir) => Some(PathBuf::from(dir)),
        None => {
            eprintln!(
                "SKIPPED {test}: ROBEL_TEST_PYTHON_BIN is not set (a Python with `pip install mcap`; .ci/run sets it)"
            );
            None
        }
    }
}

#[test]
fn the_python_mcap_package_reads_a_recording_and_its_well_known_schemas() {
    let Some(bin) = python_bin("the_python_mcap_package_reads_a_recording_and_its_well_known_schemas") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    record_sim(&path, "3");
    let script = r#"
import json, sys
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
path = sys.argv[1]
with open(path, "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    schemas = {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding, c.message_encoding)
               for c in summary.channels.values()}
    counts = {}
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    library = reader.get_header().library
with open(path, "rb") as f:
    records = sum(1 for _ in StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records)
print(json.dumps({"schemas": schemas, "counts": counts, "meta": meta, "records": records,
                  "library": library, "compression": sorted({c.compression for c in summary.chunk_indexes})}))
"#;
    let out = Command::new(bin.join("python3")).arg("-c").arg(script).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let schemas = &v["schemas"];
    for (topic, name) in [
        ("/scan", "foxglove.LaserScan"),
        ("/tf", "foxglove.FrameTransform"),
        ("/pose", "foxglove.PoseInFrame"),
        ("/pose_true", "foxglove.PoseInFrame"),
        ("/plan", "foxglove.SceneUpdate"),
        ("/band", "foxglove.SceneUpdate"),
        ("/map", "foxglove.SceneUpdate"),
    ] {
        assert_eq!(schemas[topic], serde_json::json!([name, "protobuf", "protobuf"]), "{topic}: {schemas}");
    }
    assert_eq!(schemas["laser_scan"], serde_json::json!(["robel.LaserScan", "jsonschema", "json"]));
    let rec = Recording::open(&path).unwrap();
    let all: BTreeMap<String, u64> =
        rec.topics().into_iter().chain(rec.other_topics()).filter(|(_, n)| *n > 0).collect();
    let counts: BTreeMap<String, u64> = serde_json::from_value(v["counts"].clone()).unwrap();
    assert_eq!(counts, all, "the same messages");
    assert_eq!(v["meta"]["robel.run"]["seed"], "3");
    assert_eq!(v["compression"], serde_json::json!(["zstd"]));
    assert!(v["records"].as_u64().unwrap() > 0 && v["library"].as_str().unwrap().starts_with("robel "));
}
