//! The README's QoS table is the one the code uses.

#[test]
fn readme_qos_table_is_current() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let start = readme
        .find("<!-- qos-table -->\n")
        .expect("qos-table marker")
        + "<!-- qos-table -->\n".len();
    let end = readme.find("<!-- /qos-table -->").expect("end marker");
    assert_eq!(
        &readme[start..end],
        limbact_ros::qos::markdown_table(),
        "update the QoS table in libs/ros/README.md"
    );
}
