//! Bag writer, reader and reindex without DDS: round trip, torn files, corrupt files.
use graph::bag::{reindex, BagReader, BagWriter};
use graph::qos::default_qos;
use nerfpush_msgs::{cdr, Pose2D, RosMessage};

fn write_bag(dir: &std::path::Path, n: usize) -> Vec<u8> {
    let mut w = BagWriter::create(dir).unwrap();
    let ch = w.add_channel("/object/pose2d", Pose2D::TYPE_NAME, None, &[default_qos()]).unwrap();
    let other = w.add_channel("/custom", "some_pkg/msg/Unknown", None, &[]).unwrap();
    for i in 0..n {
        let data = cdr::to_cdr(&Pose2D::new(i as f64, 0.0, 0.0)).unwrap();
        w.write(ch, 1_000 + i as i64, 900 + i as i64, &data).unwrap();
        if i % 10 == 0 {
            w.write(other, 1_000 + i as i64, 1_000 + i as i64, &[0, 1, 0, 0, 42, 0, 0, 0]).unwrap();
            w.flush().unwrap();
        }
    }
    let meta = w.finish().unwrap();
    assert_eq!(meta.message_count as usize, n + n.div_ceil(10));
    std::fs::read(dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_str().unwrap()))).unwrap()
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
    assert_eq!(ch.schema.as_deref(), Some("float64 x\nfloat64 y\nfloat64 theta\n"));
    assert_eq!(ch.offered_qos, vec![default_qos()]);
    assert_eq!(ch.message_count, 50);
    let xs: Vec<f64> = r.messages().filter(|m| m.channel_id == ch.id).map(|m| cdr::from_cdr::<Pose2D>(m.data).unwrap().x).collect();
    assert_eq!(xs, (0..50).map(|i| i as f64).collect::<Vec<_>>());
    let first = r.messages().next().unwrap();
    assert_eq!((first.log_time, first.publish_time), (1_000, 900));
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(yaml.contains("message_count: 55") && yaml.contains("b_0.mcap") && yaml.contains("reliability: reliable"), "{yaml}");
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
    assert!(std::fs::read_to_string(dir.join("metadata.yaml")).unwrap().contains(&format!("message_count: {readable}")));
}

#[test]
fn corrupt_inputs_are_errors_that_say_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let junk = tmp.path().join("junk.mcap");
    std::fs::write(&junk, b"definitely not mcap").unwrap();
    let e = BagReader::open(&junk).err().unwrap().to_string();
    assert!(e.contains("not an MCAP file") && e.contains("junk.mcap"), "{e}");
    let e = BagReader::open(&tmp.path().join("missing")).err().unwrap().to_string();
    assert!(e.contains("missing"), "{e}");
    let empty_dir = tmp.path().join("empty");
    std::fs::create_dir(&empty_dir).unwrap();
    assert!(BagReader::open(&empty_dir).err().unwrap().to_string().contains("no .mcap file"));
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
    assert!(BagWriter::create(tmp.path()).err().unwrap().to_string().contains("already exists"));
}
