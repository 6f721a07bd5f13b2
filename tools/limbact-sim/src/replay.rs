//! `limbact-sim replay`: the plant open loop on a recorded valve input.

use limbact_hydraulics::{LoadCondition, Mechanics, Plant, PlantOutputs, PlantParams};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;

pub const OUTPUT_COLUMNS: [&str; 11] = [
    "t",
    "u",
    "x_v",
    "p_a",
    "p_b",
    "q_act",
    "qd_act",
    "q_load",
    "qd_load",
    "torque_act",
    "torque_spring",
];

fn output_row(t: f64, u: f64, o: &PlantOutputs) -> [f64; 11] {
    [
        t,
        u,
        o.spool_position_m,
        o.chamber_pressure_a_pa,
        o.chamber_pressure_b_pa,
        o.q_act_rad,
        o.qd_act_rad_s,
        o.q_load_rad,
        o.qd_load_rad_s,
        o.torque_act_nm,
        o.torque_spring_nm,
    ]
}

/// A CSV table with a header; cells parsed as numbers. Errors name the file and line.
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    /// 1-based line number of each row in the file
    pub lines: Vec<usize>,
}

pub fn read_csv(path: &Path) -> Result<Table, String> {
    let f =
        std::fs::File::open(path).map_err(|e| format!("{}: cannot open: {e}", path.display()))?;
    let mut lines = BufReader::new(f).lines().enumerate();
    let header = loop {
        match lines.next() {
            None => {
                return Err(format!(
                    "{}: empty file, expected a header line",
                    path.display()
                ))
            }
            Some((i, line)) => {
                let line = line.map_err(|e| format!("{}:{}: {e}", path.display(), i + 1))?;
                if !line.trim().is_empty() {
                    break line;
                }
            }
        }
    };
    let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let mut rows = Vec::new();
    let mut numbers = Vec::new();
    for (i, line) in lines {
        let line_no = i + 1;
        let line = line.map_err(|e| format!("{}:{line_no}: {e}", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != columns.len() {
            return Err(format!(
                "{}:{line_no}: {} cells, the header has {}",
                path.display(),
                cells.len(),
                columns.len()
            ));
        }
        let mut row = Vec::with_capacity(cells.len());
        for (c, cell) in cells.iter().enumerate() {
            let v: f64 = cell.trim().parse().map_err(|_| {
                format!(
                    "{}:{line_no}: column '{}': '{}' is not a number",
                    path.display(),
                    columns[c],
                    cell.trim()
                )
            })?;
            if !v.is_finite() {
                return Err(format!(
                    "{}:{line_no}: column '{}': {v} is not finite",
                    path.display(),
                    columns[c]
                ));
            }
            row.push(v);
        }
        rows.push(row);
        numbers.push(line_no);
    }
    Ok(Table {
        columns,
        rows,
        lines: numbers,
    })
}

impl Table {
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// Replays `input` (t,u) through the plant; returns the output rows.
pub fn replay(
    params: PlantParams,
    input: &Table,
    input_name: &str,
) -> Result<Vec<[f64; 11]>, String> {
    let (Some(ct), Some(cu)) = (input.column("t"), input.column("u")) else {
        return Err(format!(
            "{input_name}: header must have columns 't' and 'u', found: {}",
            input.columns.join(",")
        ));
    };
    let mut plant = Plant::new(params).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(input.rows.len());
    let mut previous: Option<(f64, f64)> = None;
    for (row, line) in input.rows.iter().zip(&input.lines) {
        let (t, u) = (row[ct], row[cu]);
        if let Some((t_prev, u_prev)) = previous {
            if t < t_prev {
                return Err(format!(
                    "{input_name}:{line}: time goes backwards ({t} s after {t_prev} s)"
                ));
            }
            plant
                .advance(u_prev, t - t_prev)
                .map_err(|e| format!("{input_name}:{line}: {e}"))?;
        }
        // the plant's state at t, with u applied from t on
        plant
            .advance(u, 0.0)
            .map_err(|e| format!("{input_name}:{line}: {e}"))?;
        out.push(output_row(t, u, &plant.outputs()));
        previous = Some((t, u));
    }
    Ok(out)
}

pub fn run(
    params: Option<&Path>,
    mechanics: Mechanics,
    load: LoadCondition,
    input: &Path,
    output: &Path,
    compare: Option<&Path>,
) -> Result<(), String> {
    let mut plant_params = match params {
        None => PlantParams::default(),
        Some(p) => {
            let file = limbact_params::ParamsFile::load(p).map_err(|e| e.to_string())?;
            if !file.applies_to("/plant_sim") {
                return Err(format!(
                    "{}: no section applies to node /plant_sim",
                    p.display()
                ));
            }
            file.deserialize_node("/plant_sim")
                .map_err(|e| e.to_string())?
        }
    };
    plant_params.mechanics = mechanics;
    plant_params.load = load;
    let table = read_csv(input)?;
    let rows = replay(plant_params, &table, &input.display().to_string())?;
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(output)
            .map_err(|e| format!("{}: cannot create: {e}", output.display()))?,
    );
    let io = |e: std::io::Error| format!("{}: {e}", output.display());
    writeln!(f, "{}", OUTPUT_COLUMNS.join(",")).map_err(io)?;
    for r in &rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        writeln!(f, "{}", cells.join(",")).map_err(io)?;
    }
    f.flush().map_err(io)?;
    eprintln!("{} rows written to {}", rows.len(), output.display());
    if let Some(m) = compare {
        print!(
            "{}",
            compare_with(&rows, &read_csv(m)?, &m.display().to_string())?
        );
    }
    Ok(())
}

/// Per-signal RMS error and variance accounted for of the simulation against a measurement.
pub fn compare_with(sim: &[[f64; 11]], measured: &Table, name: &str) -> Result<String, String> {
    if measured.rows.len() != sim.len() {
        return Err(format!(
            "{name}: {} rows, the replay has {} (one per input row)",
            measured.rows.len(),
            sim.len()
        ));
    }
    for c in &measured.columns {
        if !OUTPUT_COLUMNS.contains(&c.as_str()) {
            return Err(format!(
                "{name}: unknown column '{c}'; expected a subset of {}",
                OUTPUT_COLUMNS.join(",")
            ));
        }
    }
    if let Some(ct) = measured.column("t") {
        for (i, (row, line)) in measured.rows.iter().zip(&measured.lines).enumerate() {
            if (row[ct] - sim[i][0]).abs() > 1e-9 * sim[i][0].abs().max(1.0) {
                return Err(format!(
                    "{name}:{line}: t = {} but the input row has t = {}",
                    row[ct], sim[i][0]
                ));
            }
        }
    }
    let mut s = format!("{:<14} {:>14} {:>9}\n", "signal", "rms error", "VAF %");
    for (c, col) in measured.columns.iter().enumerate() {
        if col == "t" || col == "u" {
            continue;
        }
        let k = OUTPUT_COLUMNS.iter().position(|o| o == col).unwrap_or(0);
        let m: Vec<f64> = measured.rows.iter().map(|r| r[c]).collect();
        let y: Vec<f64> = sim.iter().map(|r| r[k]).collect();
        let rms = limbact_experiments::metrics::rms_error(&m, &y);
        let vaf = limbact_experiments::metrics::variance_accounted_for_pct(&m, &y);
        s.push_str(&format!("{col:<14} {rms:>14.6e} {vaf:>9.2}\n"));
    }
    Ok(s)
}
