//! `limbact-sim replay`: the plant open loop on a recorded valve input.

#[allow(unused_imports)]
use anyhow::{anyhow, Context};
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

pub fn read_csv(path: &Path) -> anyhow::Result<Table> {
    let f =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut lines = BufReader::new(f).lines().enumerate();
    let header = loop {
        match lines.next() {
            None => {
                return Err(anyhow!(
                    "{}: empty file, expected a header line",
                    path.display()
                ))
            }
            Some((i, line)) => {
                let line = line.with_context(|| format!("{}:{}", path.display(), i + 1))?;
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
        let line = line.with_context(|| format!("{}:{line_no}", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != columns.len() {
            return Err(anyhow!(
                "{}:{line_no}: {} cells, the header has {}",
                path.display(),
                cells.len(),
                columns.len()
            ));
        }
        let mut row = Vec::with_capacity(cells.len());
        for (c, cell) in cells.iter().enumerate() {
            let v: f64 = cell.trim().parse().map_err(|_| {
                anyhow!(
                    "{}:{line_no}: column '{}': '{}' is not a number",
                    path.display(),
                    columns[c],
                    cell.trim()
                )
            })?;
            if !v.is_finite() {
                return Err(anyhow!(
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
) -> anyhow::Result<Vec<[f64; 11]>> {
    let (Some(ct), Some(cu)) = (input.column("t"), input.column("u")) else {
        return Err(anyhow!(
            "{input_name}: header must have columns 't' and 'u', found: {}",
            input.columns.join(",")
        ));
    };
    let mut plant = Plant::new(params)?;
    let mut out = Vec::with_capacity(input.rows.len());
    let mut previous: Option<(f64, f64)> = None;
    for (row, line) in input.rows.iter().zip(&input.lines) {
        let (t, u) = (row[ct], row[cu]);
        if let Some((t_prev, u_prev)) = previous {
            if t < t_prev {
                return Err(anyhow!(
                    "{input_name}:{line}: time goes backwards ({t} s after {t_prev} s)"
                ));
            }
            plant
                .advance(u_prev, t - t_prev)
                .with_context(|| format!("{input_name}:{line}"))?;
        }
        // the plant's state at t, with u applied from t on
        plant
            .advance(u, 0.0)
            .with_context(|| format!("{input_name}:{line}"))?;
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
) -> anyhow::Result<()> {
    let mut plant_params = match params {
        None => PlantParams::default(),
        Some(p) => {
            let file = limbact_params::ParamsFile::load(p)?;
            if !file.applies_to("/plant_sim") {
                return Err(anyhow!(
                    "{}: no section applies to node /plant_sim",
                    p.display()
                ));
            }
            file.deserialize_node("/plant_sim")?
        }
    };
    plant_params.mechanics = mechanics;
    plant_params.load = load;
    let table = read_csv(input)?;
    let rows = replay(plant_params, &table, &input.display().to_string())?;
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(output)
            .with_context(|| format!("{}: cannot create", output.display()))?,
    );
    let io = |e: std::io::Error| anyhow::Error::new(e).context(output.display().to_string());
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
pub fn compare_with(sim: &[[f64; 11]], measured: &Table, name: &str) -> anyhow::Result<String> {
    if measured.rows.len() != sim.len() {
        return Err(anyhow!(
            "{name}: {} rows, the replay has {} (one per input row)",
            measured.rows.len(),
            sim.len()
        ));
    }
    for c in &measured.columns {
        if !OUTPUT_COLUMNS.contains(&c.as_str()) {
            return Err(anyhow!(
                "{name}: unknown column '{c}'; expected a subset of {}",
                OUTPUT_COLUMNS.join(",")
            ));
        }
    }
    if let Some(ct) = measured.column("t") {
        for (i, (row, line)) in measured.rows.iter().zip(&measured.lines).enumerate() {
            if (row[ct] - sim[i][0]).abs() > 1e-9 * sim[i][0].abs().max(1.0) {
                return Err(anyhow!(
                    "{name}:{line}: t = {} but the input row has t = {}",
                    row[ct],
                    sim[i][0]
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
