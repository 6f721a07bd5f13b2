//! A rosbag2 bag folder: `metadata.yaml` and one MCAP file (`<name>_0.mcap`), profile `ros2`,
//! schemas `ros2msg`, messages `cdr` (with the 4-byte encapsulation header, as rclpy serialises).

use crate::mcap::McapWriter;
use crate::schemas;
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

fn yaml_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

/// Writes `dir/metadata.yaml` and `dir/<name>_0.mcap`; topics with no messages are still listed.
pub fn write_bag(dir: &Path, name: &str, topics: &[TopicMessages]) -> Result<BagInfo, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let file_name = format!("{name}_0.mcap");
    let mcap_path = dir.join(&file_name);
    let file = std::fs::File::create(&mcap_path)
        .map_err(|e| format!("cannot create {}: {e}", mcap_path.display()))?;
    let io = |e: std::io::Error| format!("writing {}: {e}", mcap_path.display());
    let mut w = McapWriter::new(BufWriter::new(file), "ros2", "limbact_recording").map_err(io)?;
    let mut schema_ids: BTreeMap<String, u16> = BTreeMap::new();
    let mut channel_ids = Vec::new();
    for t in topics {
        let schema = match schema_ids.get(&t.ros_type) {
            Some(id) => *id,
            None => {
                let text = schemas::ros2msg(&t.ros_type)
                    .ok_or_else(|| format!("no ros2msg definition for {}", t.ros_type))?;
                let id = w
                    .add_schema(&t.ros_type, "ros2msg", text.as_bytes())
                    .map_err(io)?;
                schema_ids.insert(t.ros_type.clone(), id);
                id
            }
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        channel_ids.push(
            w.add_channel(schema, &t.topic, "cdr", metadata)
                .map_err(io)?,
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
    for (time, ti, mi) in &all {
        w.add_message(channel_ids[*ti], *time, *time, &topics[*ti].messages[*mi].1)
            .map_err(io)?;
    }
    w.finish().map_err(io)?;

    let count = all.len() as u64;
    let start = all.first().map_or(0, |m| m.0);
    let end = all.last().map_or(0, |m| m.0);
    let mut y = String::new();
    y.push_str("rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n");
    y.push_str(&format!("  duration:\n    nanoseconds: {}\n", end - start));
    y.push_str(&format!(
        "  starting_time:\n    nanoseconds_since_epoch: {start}\n"
    ));
    y.push_str(&format!(
        "  message_count: {count}\n  topics_with_message_count:\n"
    ));
    for t in topics {
        y.push_str(&format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n        type_description_hash: \"\"\n      message_count: {}\n",
            yaml_string(&t.topic),
            yaml_string(&t.ros_type),
            t.messages.len()
        ));
    }
    y.push_str("  compression_format: \"\"\n  compression_mode: \"\"\n");
    y.push_str(&format!(
        "  relative_file_paths:\n    - {}\n",
        yaml_string(&file_name)
    ));
    y.push_str(&format!(
        "  files:\n    - path: {}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {}\n      message_count: {count}\n",
        yaml_string(&file_name),
        end - start
    ));
    y.push_str("  custom_data: ~\n  ros_distro: \"\"\n");
    let meta = dir.join("metadata.yaml");
    std::fs::write(&meta, y).map_err(|e| format!("cannot write {}: {e}", meta.display()))?;
    Ok(BagInfo {
        dir: dir.to_path_buf(),
        mcap: mcap_path,
        message_count: count,
    })
}
