//! The scenario's `/diagnostics`: one status per experiment (`scenario: experiment <id>`: where it
//! is in the matrix, periods done, samples recorded and lost, result and metrics) and one for the
//! matrix (`scenario: matrix`: experiments done of all). Published when an experiment starts,
//! about once a second while it runs, and when it ends (done, samples lost, or failed).

use limbact_experiments::ExperimentResult;
use limbact_recording::run::RunRecording;
use limbact_ros::diagnostics::{Diagnostics, Level, Status};
use std::time::{Duration, Instant};

/// How often a running experiment's progress is published.
const PROGRESS_EVERY: Duration = Duration::from_secs(1);
/// After the last status: time for reliable readers to receive it before the process ends (the
/// DDS writer has no wait for acknowledgements).
const LINGER: Duration = Duration::from_millis(500);

/// The experiment being run and how far the matrix is.
pub struct MatrixStatus<'a> {
    diagnostics: &'a Diagnostics,
    hardware_id: String,
    experiments: usize,
    finished: usize,
    index: usize,
    id: String,
    periods_total: usize,
    started: Instant,
    last_published: Instant,
}

impl<'a> MatrixStatus<'a> {
    pub fn new(diagnostics: &'a Diagnostics, namespace: &str, experiments: usize) -> Self {
        Self {
            diagnostics,
            hardware_id: namespace.to_string(),
            experiments,
            finished: 0,
            index: 0,
            id: String::new(),
            periods_total: 0,
            started: Instant::now(),
            last_published: Instant::now(),
        }
    }

    /// When the current experiment started (its set-up included).
    pub fn started_at(&self) -> Instant {
        self.started
    }

    fn experiment(
        &self,
        level: Level,
        state: &str,
        message: String,
        periods_done: usize,
    ) -> Status {
        let percent = if self.periods_total == 0 {
            0.0
        } else {
            100.0 * periods_done as f64 / self.periods_total as f64
        };
        Status::new(level, &format!("experiment {}", self.id), message)
            .hardware_id(&self.hardware_id)
            .value("experiment", &self.id)
            .value("index", self.index + 1)
            .value("of", self.experiments)
            .value("state", state)
            .value("periods_done", periods_done)
            .value("periods_total", self.periods_total)
            .value("progress_percent", format!("{percent:.1}"))
    }

    fn matrix(&self, level: Level) -> Status {
        Status::new(
            level,
            "matrix",
            format!(
                "{} of {} experiments done; running {}",
                self.finished, self.experiments, self.id
            ),
        )
        .hardware_id(&self.hardware_id)
        .value("experiments_done", self.finished)
        .value("experiments", self.experiments)
        .value("current", &self.id)
    }

    fn publish(&mut self, level: Level, experiment: Status) {
        self.last_published = Instant::now();
        let matrix = self.matrix(level);
        if let Err(e) = self.diagnostics.publish([matrix, experiment]) {
            eprintln!("scenario: cannot publish /diagnostics: {e}");
        }
    }

    /// Experiment `index` of the matrix (`id`, `periods` controller periods) starts.
    pub fn start(&mut self, index: usize, id: &str, periods: usize) {
        self.index = index;
        self.id = id.to_string();
        self.periods_total = periods;
        self.started = Instant::now();
        let s = self.experiment(Level::Ok, "running", format!("{id}: starting"), 0);
        self.publish(Level::Ok, s);
    }

    /// `done` periods of the current experiment are answered (published at most once a second).
    pub fn progress(&mut self, done: usize) {
        if self.last_published.elapsed() < PROGRESS_EVERY {
            return;
        }
        let s = self.experiment(
            Level::Ok,
            "running",
            format!("{}: period {done} of {}", self.id, self.periods_total),
            done,
        );
        self.publish(Level::Ok, s);
    }

    /// The current experiment ended with its recording and result.
    pub fn done(&mut self, rec: &RunRecording, result: &ExperimentResult) {
        self.finished += 1;
        let lost = rec.samples_lost();
        let (level, state) = if lost == 0 {
            (Level::Ok, "done")
        } else {
            (Level::Warn, "done, samples lost")
        };
        let mut s = self
            .experiment(
                level,
                state,
                format!(
                    "{}: {state}, {} periods, {} samples recorded, {lost} lost",
                    self.id,
                    rec.periods(),
                    rec.samples_recorded()
                ),
                rec.periods(),
            )
            .value("samples_recorded", rec.samples_recorded())
            .value("samples_lost", lost)
            .value("result", state);
        // the metrics of the result (the Bode points stay in summary.json)
        if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(result) {
            for (k, v) in m {
                if matches!(k.as_str(), "id" | "bode") {
                    continue;
                }
                s = s.value(k, v.as_str().map(str::to_string).unwrap_or(v.to_string()));
            }
        }
        self.publish(level, s);
    }

    /// The current experiment lost samples in lockstep (the job stops): `why` names them.
    pub fn samples_lost(&mut self, rec: &RunRecording, why: &str) {
        let s = self
            .experiment(Level::Error, "samples lost", why.to_string(), rec.periods())
            .value("samples_recorded", rec.samples_recorded())
            .value("samples_lost", rec.samples_lost())
            .value("result", "samples lost");
        self.publish(Level::Error, s);
        std::thread::sleep(LINGER);
    }

    /// The current experiment could not be set up or run: `why`.
    pub fn failed(&mut self, why: &str) {
        let s = self
            .experiment(Level::Error, "failed", why.to_string(), 0)
            .value("result", format!("failed: {why}"));
        self.publish(Level::Error, s);
        std::thread::sleep(LINGER);
    }

    /// Every experiment is done and the results are written (`out`): the last matrix status.
    pub fn finish(&mut self, out: &str) {
        let matrix = Status::new(
            Level::Ok,
            "matrix",
            format!(
                "all {} experiments done; results in {out}",
                self.experiments
            ),
        )
        .hardware_id(&self.hardware_id)
        .value("experiments_done", self.finished)
        .value("experiments", self.experiments)
        .value("current", "");
        if let Err(e) = self.diagnostics.publish([matrix]) {
            eprintln!("scenario: cannot publish /diagnostics: {e}");
        }
        std::thread::sleep(LINGER);
    }
}
