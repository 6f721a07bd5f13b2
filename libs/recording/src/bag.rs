//! A rosbag2 bag folder: `metadata.yaml` and one MCAP file (`<name>_0.mcap`), profile `ros2`,
//! schemas `ros2msg`, messages `cdr` (with the 4-byte encapsulation header, as rclpy serialises).
//! The MCAP file is written by the `mcap` crate: zstd-compressed chunks with CRCs, message and
//! chunk indexes, statistics, summary offsets, and CRCs of the data and summary sections.

use crate::schemas;
use crate::RecordingError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// One topic's messages: (log time ns, CDR bytes), in time order.
#[derive(Debug, Clone)]
pub struct TopicMessages {
    pub topic: String,
    pub ros_type: String,
    pub messages: Vec<(u64, Vec<u8>)>,
}

/// What was written.
#[derive(Debug, Clone)]
pub struct BagInfo {
    pub dir: PathBuf,
    pub mcap: PathBuf,
    pub message_count: u64,
}

/// Chunks are closed when their uncompressed records reach this size.
pub const CHUNK_TARGET_BYTES: u64 = 1 << 20;

/// The chunk compression of the MCAP file (rosbag2's MCAP plugin and `rosbags` read it).
pub const CHUNK_COMPRESSION: &str = "zstd";

/// `metadata.yaml` of a rosbag2 bag (version 8, `rosbag2_storage/bag_metadata.hpp`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: NanosecondsSinceEpoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithMessageCount>,
    /// empty: the bag is not compressed as a whole (the MCAP chunks are, inside the file)
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInformation>,
    pub custom_data: Option<BTreeMap<String, String>>,
    pub ros_distro: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithMessageCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub ros_type: String,
    pub serialization_format: String,
    pub offered_qos_profiles: String,
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileInformation {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

impl BagMetadataFile {
    /// The metadata of a bag of one MCAP file holding `topics`, `count` messages from `start` to
    /// `end` (ns).
    pub fn new(
        file_name: &str,
        topics: &[TopicMessages],
        count: u64,
        start: u64,
        end: u64,
    ) -> Self {
        let duration = Nanoseconds {
            nanoseconds: end - start,
        };
        let starting_time = NanosecondsSinceEpoch {
            nanoseconds_since_epoch: start,
        };
        Self {
            rosbag2_bagfile_information: BagMetadata {
                version: 8,
                storage_identifier: "mcap".into(),
                duration,
                starting_time,
                message_count: count,
                topics_with_message_count: topics
                    .iter()
                    .map(|t| TopicWithMessageCount {
                        topic_metadata: TopicMetadata {
                            name: t.topic.clone(),
                            ros_type: t.ros_type.clone(),
                            serialization_format: "cdr".into(),
                            offered_qos_profiles: String::new(),
                            type_description_hash: String::new(),
                        },
                        message_count: t.messages.len() as u64,
                    })
                    .collect(),
                compression_format: String::new(),
                compression_mode: String::new(),
                relative_file_paths: vec![file_name.to_string()],
                files: vec![FileInformation {
                    path: file_name.to_string(),
                    starting_time,
                    duration,
                    message_count: count,
                }],
                custom_data: None,
                ros_distro: String::new(),
            },
        }
    }
}

/// The MCAP writer's options: profile `ros2`, zstd chunks of [`CHUNK_TARGET_BYTES`], every CRC and
/// index (the crate's defaults), compression on the calling thread (results do not depend on the
/// machine's core count).
fn write_options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("limbact_recording ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(CHUNK_TARGET_BYTES))
        .compression_threads(0)
        .calculate_chunk_crcs(true)
        .calculate_data_section_crc(true)
        .calculate_summary_section_crc(true)
}

/// Writes `dir/metadata.yaml` and `dir/<name>_0.mcap`; topics with no messages are still listed.
pub fn write_bag(
    dir: &Path,
    name: &str,
    topics: &[TopicMessages],
) -> Result<BagInfo, RecordingError> {
    std::fs::create_dir_all(dir).map_err(|source| RecordingError::Create {
        path: dir.to_path_buf(),
        source,
    })?;
    let file_name = format!("{name}_0.mcap");
    let mcap_path = dir.join(&file_name);
    let file = std::fs::File::create(&mcap_path).map_err(|source| RecordingError::Create {
        path: mcap_path.clone(),
        source,
    })?;
    let err = |source: mcap::McapError| RecordingError::Mcap {
        path: mcap_path.clone(),
        source,
    };
    let mut w = write_options().create(BufWriter::new(file)).map_err(err)?;
    let mut schema_ids: BTreeMap<String, u16> = BTreeMap::new();
    let mut channel_ids = Vec::new();
    let channel_metadata = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
    for t in topics {
        let schema = match schema_ids.get(&t.ros_type) {
            Some(id) => *id,
            None => {
                let text = schemas::ros2msg(&t.ros_type)
                    .ok_or_else(|| RecordingError::NoSchema(t.ros_type.clone()))?;
                let id = w
                    .add_schema(&t.ros_type, "ros2msg", text.as_bytes())
                    .map_err(err)?;
                schema_ids.insert(t.ros_type.clone(), id);
                id
            }
        };
        channel_ids.push(
            w.add_channel(schema, &t.topic, "cdr", &channel_metadata)
                .map_err(err)?,
        );
    }
    // merge by time; within one instant keep the topic order
    let mut all: Vec<(u64, usize, usize)> = Vec::new();
    for (ti, t) in topics.iter().enumerate() {
        for (mi, (time, _)) in t.messages.iter().enumerate() {
            all.push((*time, ti, mi));
        }
    }
    all.sort_unstable();
    let mut sequence_per_channel = vec![0u32; topics.len()];
    for (time, ti, mi) in &all {
        sequence_per_channel[*ti] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel_ids[*ti],
            sequence: sequence_per_channel[*ti],
            log_time: *time,
            publish_time: *time,
        };
        w.write_to_known_channel(&header, &topics[*ti].messages[*mi].1)
            .map_err(err)?;
    }
    w.finish().map_err(err)?;
    drop(w);

    let count = all.len() as u64;
    let start = all.first().map_or(0, |m| m.0);
    let end = all.last().map_or(0, |m| m.0);
    let metadata = BagMetadataFile::new(&file_name, topics, count, start, end);
    let yaml = serde_norway::to_string(&metadata).map_err(|source| RecordingError::Metadata {
        name: name.to_string(),
        source,
    })?;
    let meta = dir.join("metadata.yaml");
    std::fs::write(&meta, yaml).map_err(|source| RecordingError::Write {
        path: meta.clone(),
        source,
    })?;
    Ok(BagInfo {
        dir: dir.to_path_buf(),
        mcap: mcap_path,
        message_count: count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::records::Record;

    fn cdr_empty() -> Vec<u8> {
        vec![0, 1, 0, 0, 0, 0, 0, 0]
    }

    fn topics() -> Vec<TopicMessages> {
        vec![
            TopicMessages {
                topic: "/clock".into(),
                ros_type: "rosgraph_msgs/msg/Clock".into(),
                messages: (0..3000u64)
                    .map(|k| {
                        let mut b = vec![0, 1, 0, 0];
                        b.extend_from_slice(&((k / 1000) as i32).to_le_bytes());
                        b.extend_from_slice(&(((k % 1000) * 1_000_000) as u32).to_le_bytes());
                        (k * 1_000_000, b)
                    })
                    .collect(),
            },
            TopicMessages {
                topic: "/elbow/valve_command".into(),
                ros_type: "limbact_interfaces/msg/ValveCommand".into(),
                messages: vec![],
            },
            TopicMessages {
                topic: "/elbow/x".into(),
                ros_type: "rosgraph_msgs/msg/Clock".into(),
                messages: vec![(5, cdr_empty())],
            },
        ]
    }

    fn written(name: &str) -> (PathBuf, Vec<u8>) {
        let dir = std::env::temp_dir().join(format!("limbact-bag-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let info = write_bag(&dir, "run", &topics()).expect("bag written");
        assert_eq!(info.message_count, 3001);
        let bytes = std::fs::read(&info.mcap).expect("mcap file");
        (dir, bytes)
    }

    /// Issue 12: the MCAP file must carry compressed chunks with CRCs, a chunk index and the CRCs
    /// of its data and summary sections (the former own writer wrote none of them).
    #[test]
    fn mcap_chunks_are_compressed_and_every_crc_and_index_is_written() {
        let (dir, bytes) = written("crc");
        let mut chunks = 0;
        let mut data_section_crc = None;
        let mut summary_crc = None;
        for record in mcap::read::LinearReader::new(&bytes).expect("mcap file") {
            match record.expect("valid record") {
                Record::Chunk { header, .. } => {
                    chunks += 1;
                    assert_eq!(header.compression, CHUNK_COMPRESSION);
                    assert!(
                        header.compressed_size < header.uncompressed_size,
                        "{header:?}"
                    );
                    assert_ne!(header.uncompressed_crc, 0, "chunk without CRC");
                }
                Record::DataEnd(end) => data_section_crc = Some(end.data_section_crc),
                Record::Footer(footer) => summary_crc = Some(footer.summary_crc),
                Record::Header(h) => assert_eq!(h.profile, "ros2"),
                _ => {}
            }
        }
        assert!(chunks >= 1);
        assert_ne!(data_section_crc.expect("data end record"), 0);
        assert_ne!(summary_crc.expect("footer"), 0);
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("summary section");
        assert_eq!(summary.chunk_indexes.len(), chunks);
        assert_eq!(summary.stats.expect("statistics").message_count, 3001);
        // every message back, in time order, with the chunk CRCs checked
        let stream = mcap::MessageStream::new_with_options(
            &bytes,
            mcap::read::Options::ValidateChunkCrcs.into(),
        )
        .expect("message stream");
        let back: Vec<_> = stream.map(|m| m.expect("valid message")).collect();
        assert_eq!(back.len(), 3001);
        assert_eq!(back[0].channel.topic, "/clock");
        assert_eq!(back[1].channel.topic, "/elbow/x");
        assert_eq!(back[1].data.as_ref(), cdr_empty().as_slice());
        assert_eq!(
            back[1].channel.schema.as_ref().expect("schema").encoding,
            "ros2msg"
        );
        assert!(back.windows(2).all(|w| w[0].log_time <= w[1].log_time));
        std::fs::remove_dir_all(dir).ok();
    }

    /// A corrupted chunk is caught by its CRC.
    #[test]
    fn a_flipped_byte_in_a_chunk_fails_its_crc() {
        let (dir, mut bytes) = written("flip");
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let chunk = &summary.chunk_indexes[0];
        let at = (chunk.chunk_start_offset + chunk.chunk_length - 10) as usize;
        bytes[at] ^= 0xff;
        let result: Result<Vec<_>, _> = mcap::MessageStream::new_with_options(
            &bytes,
            mcap::read::Options::ValidateChunkCrcs.into(),
        )
        .unwrap()
        .collect();
        assert!(result.is_err());
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn metadata_yaml_reads_back_as_rosbag2_metadata() {
        let (dir, _) = written("meta");
        let text = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        let back: BagMetadataFile = serde_norway::from_str(&text).expect("metadata.yaml parses");
        let m = &back.rosbag2_bagfile_information;
        assert_eq!((m.version, m.storage_identifier.as_str()), (8, "mcap"));
        assert_eq!(m.message_count, 3001);
        assert_eq!(m.starting_time.nanoseconds_since_epoch, 0);
        assert_eq!(m.duration.nanoseconds, 2_999_000_000);
        let counts: Vec<(&str, &str, u64)> = m
            .topics_with_message_count
            .iter()
            .map(|t| {
                (
                    t.topic_metadata.name.as_str(),
                    t.topic_metadata.ros_type.as_str(),
                    t.message_count,
                )
            })
            .collect();
        assert_eq!(
            counts,
            [
                ("/clock", "rosgraph_msgs/msg/Clock", 3000),
                (
                    "/elbow/valve_command",
                    "limbact_interfaces/msg/ValveCommand",
                    0
                ),
                ("/elbow/x", "rosgraph_msgs/msg/Clock", 1),
            ]
        );
        assert_eq!(m.relative_file_paths, ["run_0.mcap"]);
        assert_eq!(m.files[0].message_count, 3001);
        assert!(m.custom_data.is_none());
        // the keys rosbag2 reads, spelled as it spells them
        for key in [
            "type: rosgraph_msgs/msg/Clock",
            "serialization_format: cdr",
            "custom_data: null",
        ] {
            assert!(text.contains(key), "{key} missing in\n{text}");
        }
        std::fs::remove_dir_all(dir).ok();
    }
}
