//! Recording: `robel sim --record` writes an MCAP file every record of
//! which reads back (checked by CRC); the same seed records the same file;
//! a recorded run replayed through the bus and recorded again gives the
//! same message sequence; bad files are refused naming the offset.

mod common;
use common::robel;

use std::path::Path;

use robel::bus::{Bus, PrefixGuard};
use robel::mcap::McapFile;
use robel::record::{all_topics, Recorder, Recording, Replayer};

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
    let f = &rec.file;
    assert!(f.data_crc_checked && f.summary_crc_checked);
    assert_eq!(f.channels.len(), all_topics().len());
    assert!(f
        .channels
        .values()
        .all(|c| c.message_encoding == "json" && f.schemas[&c.schema_id].encoding == "jsonschema"));
    let topics = rec.topics();
    for t in ["laser_scan", "pose", "odo_pose", "speed_ref", "motion", "ground_truth", "goal", "waypoints"] {
        assert!(topics[t] > 0, "{t}: {topics:?}");
    }
    // Per topic: sequence numbers count up from 0, publish stamps never go back, log time >= stamp.
    for ch in f.channels.values() {
        let ms: Vec<_> = f.messages_on(&ch.topic).collect();
        for (i, m) in ms.iter().enumerate() {
            assert_eq!(m.sequence, i as u32, "{}", ch.topic);
            assert!(m.log_time >= m.publish_time, "{}: logged before published", ch.topic);
        }
        assert!(ms.windows(2).all(|w| w[0].publish_time <= w[1].publish_time), "{}", ch.topic);
    }
    assert!(f.messages.windows(2).all(|w| w[0].log_time <= w[1].log_time), "file order is log-time order");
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
    let ordered = rec.in_log_order();
    let replayer = Replayer::new(&bus, &rec, &[], &Default::default()).unwrap();
    for m in &ordered {
        assert!(replayer.publish(m, None).unwrap());
        assert_eq!(recorder.poll(m.log_time).unwrap(), 1);
    }
    recorder.finish().unwrap();
    let back = Recording::open(&again).unwrap();
    assert_eq!(back.file.messages.len(), ordered.len());
    for (a, b) in ordered.iter().zip(&back.file.messages) {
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
    assert_eq!(summary["messages"], rec.file.messages.len() as u64);
    let _ = robel::bus::remove_unused_prefix(&format!("robel_rp_{}_", std::process::id()));
}

#[test]
fn bad_files_are_refused_naming_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    record_sim(&path, "6");
    let bytes = std::fs::read(&path).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("cut.mcap", bytes[..bytes.len() / 3].to_vec(), "truncated"),
        ("junk.mcap", b"{\"not\": \"mcap\"}".to_vec(), "offset 0: not an MCAP file"),
        (
            "flip.mcap",
            {
                let mut b = bytes.clone();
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
    // A well-formed file whose message does not decode names the message and the field.
    let mut w = robel::mcap::Writer::new(Vec::new(), "", "test").unwrap();
    let s = w.add_schema("robel.SpeedRef", "jsonschema", b"{}").unwrap();
    let c = w.add_channel(s, "speed_ref", "json", &Default::default()).unwrap();
    w.write_message(c, 0, 5, 5, br#"{"stamp_ns": 5, "v_mps": "fast", "omega_radps": 0}"#).unwrap();
    let p = dir.path().join("field.mcap");
    std::fs::write(&p, w.finish().unwrap()).unwrap();
    let e = Recording::open(&p).unwrap_err().to_string();
    assert!(e.contains("field.mcap") && e.contains("speed_ref") && e.contains("v_mps: expected a number"), "{e}");
    assert!(McapFile::parse(&std::fs::read(&p).unwrap()).is_ok());
}
