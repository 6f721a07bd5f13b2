//! The QoS table in docs/running-the-graph.md ("QoS") is the one `limbact_ros::qos` prints, so
//! it cannot drift from the code. Regenerate it with
//! `LIMBACT_UPDATE_DOCS=1 cargo test -p limbact_tests --test readme_tables`.
//! (The parameter tables, docs/parameters.md, are checked by tests/python/test_parameter_docs.py,
//! which asks the running nodes.)

use std::path::Path;

const START: &str = "<!-- graph-qos-table -->\n";
const END: &str = "<!-- /graph-qos-table -->";

#[test]
fn the_readme_qos_table_is_the_one_the_glue_prints() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/running-the-graph.md");
    let text = std::fs::read_to_string(&path).expect("docs/running-the-graph.md");
    let a = text
        .find(START)
        .expect("docs/running-the-graph.md has no <!-- graph-qos-table --> block")
        + START.len();
    let b = a + text[a..]
        .find(END)
        .expect("docs/running-the-graph.md: no <!-- /graph-qos-table --> after the table");
    let table = limbact_ros::qos::markdown_table();
    if text[a..b] == table {
        return;
    }
    if std::env::var("LIMBACT_UPDATE_DOCS").as_deref() == Ok("1") {
        std::fs::write(&path, format!("{}{table}{}", &text[..a], &text[b..]))
            .expect("write docs/running-the-graph.md");
        return;
    }
    panic!(
        "docs/running-the-graph.md's QoS table is out of date; regenerate with \
         LIMBACT_UPDATE_DOCS=1 cargo test -p limbact_tests --test readme_tables\n\
         docs/running-the-graph.md:\n{}\nlimbact_ros::qos::markdown_table():\n{table}",
        &text[a..b]
    );
}
