//! Bag writer, reader and reindex without DDS: round trip, torn files, corrupt files.
use graph::bag::{reindex, BagReader, BagWriter};
use graph::qos::default_qos;
use nerfpush_msgs::{cdr, Pose2D, RosMessage};

fn write_bag(dir: &std::path::Path, n: usize) -> Vec<u8> {
    let mut w = BagWriter::create(dir).unwrap();
    let ch = w
        .add_channel("/object/pose2d", Pose2D::TYPE_NAME, None, &[default_qos()])
        .unwrap();
    let other = w
        .add_channel("/custom", "some_pkg/msg/Unknown", None, &[])
        .unwrap();
    for i in 0..n {
        let data = cdr::to_cdr(&Pose2D::new(i as f64, 0.0, 0.0)).unwrap();
        w.write(ch, 1_000 + i as i64, 900 + i as i64, &data)
            .unwrap();
        if i % 10 == 0 {
            w.write(
                other,
                1_000 + i as i64,
                1_000 + i as i64,
                &[0, 1, 0, 0, 42, 0, 0, 0],
            )
            .unwrap();
            w.flush().unwrap();
        }
    }
    let meta = w.finish().unwrap();
    assert_eq!(meta.message_count as usize, n + n.div_ceil(10));
    std::fs::read(dir.join(format!(
        "{}_0.mcap",
        dir.file_name().unwrap().to_str().unwrap()
    )))
    .unwrap()
}

#[test]
fn round_trip_keeps_every_message_schema_and_qos() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("b");
    write_bag(&dir, 50);
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(r.truncated(), None);
    assert_eq!(r.profile(), "ros2");
    assert_eq!(r.message_count(), 55);
    let ch = r.channels().find(|c| c.topic == "/object/pose2d").unwrap();
    assert_eq!(ch.type_name, "geometry_msgs/msg/Pose2D");
    assert_eq!(
        ch.schema.as_deref(),
        Some("float64 x\nfloat64 y\nfloat64 theta\n")
    );
    assert_eq!(ch.offered_qos, vec![default_qos()]);
    assert_eq!(ch.message_count, 50);
    // rosbag2's type hash of the type (nerfpush_msgs' RIHS01 table); empty for an unknown type.
    assert_eq!(ch.type_hash, Pose2D::type_hash());
    assert_eq!(
        ch.type_hash,
        "RIHS01_d68efa5b46e70f7b16ca23085474fdac5a44b638783ec42f661da64da4724ccc"
    );
    let custom = r.channels().find(|c| c.topic == "/custom").unwrap();
    assert_eq!(custom.type_hash, "");
    let xs: Vec<f64> = r
        .messages()
        .filter(|m| m.channel_id == ch.id)
        .map(|m| cdr::from_cdr::<Pose2D>(m.data).unwrap().x)
        .collect();
    assert_eq!(xs, (0..50).map(|i| i as f64).collect::<Vec<_>>());
    let first = r.messages().next().unwrap();
    assert_eq!((first.log_time, first.publish_time), (1_000, 900));
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(
        yaml.contains("message_count: 55")
            && yaml.contains("b_0.mcap")
            && yaml.contains("reliability: reliable"),
        "{yaml}"
    );
    let meta: serde_yaml::Value = serde_yaml::from_str(&yaml).unwrap();
    let hashes: Vec<(&str, &str)> = meta["rosbag2_bagfile_information"]
        ["topics_with_message_count"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["topic_metadata"]["name"].as_str().unwrap(),
                t["topic_metadata"]["type_description_hash"]
                    .as_str()
                    .unwrap(),
            )
        })
        .collect();
    assert_eq!(
        hashes,
        [
            ("/object/pose2d", Pose2D::type_hash().as_str()),
            ("/custom", "")
        ]
    );
}

#[test]
fn every_known_type_gets_its_hash_in_channel_and_metadata() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("all");
    let mut w = BagWriter::create(&dir).unwrap();
    let table = nerfpush_msgs::type_hash::all_type_hashes();
    for (i, name) in table.keys().enumerate() {
        w.add_channel(&format!("/t{i}"), name, None, &[]).unwrap();
    }
    let meta = w.finish().unwrap();
    for t in &meta.topics {
        assert_eq!(&t.type_description_hash, &table[&t.type_name]);
    }
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(r.channels().count(), table.len());
    for c in r.channels() {
        assert_eq!(&c.type_hash, &table[&c.type_name], "{}", c.topic);
    }
}

#[test]
fn torn_file_reads_up_to_its_last_chunk_and_reindex_repairs_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("torn");
    let bytes = write_bag(&dir, 100);
    let mcap = dir.join("torn_0.mcap");
    // Cut the file in the middle of the data section: the summary is gone, the tail torn.
    std::fs::write(&mcap, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let r = BagReader::open(&dir).unwrap();
    assert!(r.truncated().is_some());
    let readable = r.message_count();
    assert!(readable > 20 && readable < 110, "{readable}");
    let (meta, truncated) = reindex(&dir).unwrap();
    assert!(truncated);
    assert_eq!(meta.message_count as usize, readable);
    let again = BagReader::open(&dir).unwrap();
    assert_eq!(again.truncated(), None);
    assert_eq!(again.message_count(), readable);
    // The type hashes survive the rebuild.
    let hashes: Vec<(String, String)> = again
        .channels()
        .map(|c| (c.topic.clone(), c.type_hash.clone()))
        .collect();
    assert_eq!(
        hashes,
        [
            ("/object/pose2d".to_string(), Pose2D::type_hash()),
            ("/custom".to_string(), String::new())
        ]
    );
    assert!(meta
        .topics
        .iter()
        .any(|t| t.type_description_hash == Pose2D::type_hash()));
    assert!(std::fs::read_to_string(dir.join("metadata.yaml"))
        .unwrap()
        .contains(&format!("message_count: {readable}")));
}

#[test]
fn corrupt_inputs_are_errors_that_say_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let junk = tmp.path().join("junk.mcap");
    std::fs::write(&junk, b"definitely not mcap").unwrap();
    let e = BagReader::open(&junk).err().unwrap().to_string();
    assert!(
        e.contains("not an MCAP file") && e.contains("junk.mcap"),
        "{e}"
    );
    let e = BagReader::open(&tmp.path().join("missing"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("missing"), "{e}");
    let empty_dir = tmp.path().join("empty");
    std::fs::create_dir(&empty_dir).unwrap();
    assert!(BagReader::open(&empty_dir)
        .err()
        .unwrap()
        .to_string()
        .contains("no .mcap file"));
    // Every prefix of a valid file opens or fails cleanly, never panics.
    let dir = tmp.path().join("p");
    let bytes = write_bag(&dir, 5);
    for cut in (0..bytes.len()).step_by(7) {
        let f = tmp.path().join("prefix.mcap");
        std::fs::write(&f, &bytes[..cut]).unwrap();
        let _ = BagReader::open(&f);
    }
}

#[test]
fn an_existing_directory_is_never_written_over() {
    let tmp = tempfile::tempdir().unwrap();
    assert!(BagWriter::create(tmp.path())
        .err()
        .unwrap()
        .to_string()
        .contains("already exists"));
}

#[test]
fn reindex_keeps_a_hash_the_bag_has_for_a_type_we_do_not_know() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("foreign");
    let theirs = format!("RIHS01_{}", "ab".repeat(32));
    let mut w = BagWriter::create(&dir).unwrap();
    let ch = w
        .add_channel_with_hash("/foreign", "other_pkg/msg/Thing", None, &[], Some(&theirs))
        .unwrap();
    let known = w
        .add_channel_with_hash("/pose", Pose2D::TYPE_NAME, None, &[], None)
        .unwrap();
    w.write(ch, 1, 1, &[0, 1, 0, 0]).unwrap();
    w.write(known, 2, 2, &cdr::to_cdr(&Pose2D::default()).unwrap())
        .unwrap();
    w.finish().unwrap();
    let (meta, _) = reindex(&dir).unwrap();
    let hashes: Vec<&str> = meta
        .topics
        .iter()
        .map(|t| t.type_description_hash.as_str())
        .collect();
    assert_eq!(hashes, [theirs.as_str(), Pose2D::type_hash().as_str()]);
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(
        r.channels()
            .map(|c| c.type_hash.clone())
            .collect::<Vec<_>>(),
        [theirs.clone(), Pose2D::type_hash()]
    );
}
