//! `hilcps watch`: the online predictor over a stream of JSON lines.

use anyhow::{Context, Result, bail};
use hilcps::files::{read_model, read_scenario};
use reach_predict::{Assessment, Observation, OnlineParams, OnlinePredictor, StateEstimate};
use serde_json::{Map, Value, json};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::Instant;

/// Predict the collision risk online: one JSON line in per step, one out.
#[derive(clap::Args)]
#[command(after_help = "\
Example:
  hilcps watch --model fixtures/model_m3_latent.json --ahead 0.5,1 --threshold 0.05 < steps.jsonl

Input, one JSON object a line on standard input:
  {\"t\": 0.52, \"state\": [..], \"covariance\": [[..]], \"input\": [..]}
  t           time since the scenario's start, on its dt grid (s); a line at the start
              time begins a new trial, otherwise times increase (a skipped step is
              predicted through without its input)
  state       the state estimate (n values)
  covariance  optional n x n covariance of the estimate; without it the state is exact
  input       optional: the input applied over the previous step (t - dt to t); with
              a latent input process it conditions the operator's latent state
Output, one JSON line per input line, flushed at once:
  {\"t\": .., \"collision_probability\": <max over the horizon, or null without a
   danger zone>, \"first_risk_t\": <first time above the threshold, or null>,
   \"alarm\": bool, \"ahead\": [{\"t\": .., \"mixture\": {..}, \"collision_probability\": ..}],
   \"latency_us\": <the update's time>}
A line that cannot be used gets {\"line\": n, \"error\": \"..\"} and the stream goes on;
the end of the input ends the run (exit 0). Look-ahead times round to the nearest step
(0.5 s is 0.52 s at dt = 0.04; each entry says its time). The horizon is the
scenario's (--horizon overrides it); the look-ahead mixtures are reduced to
max_components when larger. latency_us times the library's update (conditioning and
prediction), not the JSON.")]
pub struct Args {
    /// Human model (mixture JSON with optional \"columns\" and \"input_process\", or .postcard).
    #[arg(long)]
    model: PathBuf,
    /// Scenario file (JSON); the default scenario without it.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Look-ahead times whose mixtures are written, s, comma-separated.
    #[arg(long, value_delimiter = ',')]
    ahead: Vec<f64>,
    /// Alarm when the collision probability exceeds this anywhere in the horizon.
    #[arg(long, default_value_t = 0.05)]
    threshold: f64,
    /// Horizon, s (overrides the scenario).
    #[arg(long)]
    horizon: Option<f64>,
    /// Output file (written line by line); standard output without it.
    #[arg(long)]
    output: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let scn = super::predict::override_scenario(read_scenario(a.scenario.as_deref())?, a.horizon, None)?;
    let model = read_model(&a.model)?;
    let (sys, params) = reach_predict::scenario::setup(&scn)?;
    let human = model.human(sys.input_dim()).with_context(|| format!("cannot predict with {}", a.model.display()))?;
    if !(0.0..=1.0).contains(&a.threshold) {
        bail!("--threshold must lie in [0, 1], got {}", a.threshold);
    }
    let params = OnlineParams { predict: params.params().clone(), ahead: a.ahead.clone(), threshold: a.threshold }
        .check()
        .context("--ahead")?;
    let mut online = OnlinePredictor::new(&sys, &human, &params)?;
    let mut out: Box<dyn Write> = match &a.output {
        Some(p) => Box::new(std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?),
        None => Box::new(std::io::stdout().lock()),
    };
    let (n, cap) = (sys.state_dim(), (scn.max_components, scn.reduction));
    let stdin = std::io::stdin();
    let mut input = stdin.lock();
    let mut buf = Vec::new();
    let mut line_no = 0usize;
    loop {
        buf.clear();
        if input.read_until(b'\n', &mut buf).context("reading standard input")? == 0 {
            break;
        }
        line_no += 1;
        let reply = match answer(&mut online, &buf, n, cap) {
            Ok(v) => v,
            Err(e) => json!({"line": line_no, "error": format!("{e:#}")}),
        };
        writeln!(out, "{reply}").context("writing the output")?;
        out.flush().context("writing the output")?;
    }
    Ok(())
}

/// One input line's reply.
fn answer(online: &mut OnlinePredictor, raw: &[u8], n: usize, cap: (usize, gmm_core::Method)) -> Result<Value> {
    let text = std::str::from_utf8(raw).context("the line is not UTF-8")?;
    let v: Value = serde_json::from_str(text.trim()).context("not a JSON object")?;
    let obj = v.as_object().context("not a JSON object")?;
    for key in obj.keys() {
        if !["t", "state", "covariance", "input"].contains(&key.as_str()) {
            bail!("unknown field {key:?} (expected t, state, covariance, input)");
        }
    }
    let t = obj.get("t").and_then(Value::as_f64).context("\"t\" must be a number")?;
    let state = numbers(obj, "state")?.context("\"state\" is required")?;
    let cov = match obj.get("covariance") {
        None | Some(Value::Null) => None,
        Some(c) => Some(matrix(c, n).context("\"covariance\"")?),
    };
    let input = numbers(obj, "input")?;
    let estimate = match &cov {
        Some(c) => StateEstimate::Gaussian { mean: &state, covariance: c },
        None => StateEstimate::Known(&state),
    };
    let obs = Observation { t, state: estimate, input: input.as_deref() };
    let start = Instant::now();
    let assessment = online.update(&obs)?;
    let latency = start.elapsed();
    reply(assessment, cap, latency.as_secs_f64() * 1e6)
}

/// `cap`: the component cap of the written mixtures and the method that reduces to it.
fn reply(a: &Assessment, cap: (usize, gmm_core::Method), latency_us: f64) -> Result<Value> {
    let ahead = a
        .ahead
        .iter()
        .map(|h| {
            let m = h.mixture()?;
            let m = if m.len() > cap.0 { super::reduce_as(m, cap.1, cap.0)? } else { m };
            Ok(json!({"t": h.t, "mixture": m.to_json_value(), "collision_probability": h.collision_probability}))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(json!({
        "t": a.t, "collision_probability": a.max_collision, "first_risk_t": a.first_risk_t,
        "alarm": a.alarm, "ahead": ahead, "latency_us": (latency_us * 10.0).round() / 10.0,
    }))
}

/// An optional array of finite numbers.
fn numbers(obj: &Map<String, Value>, key: &str) -> Result<Option<Vec<f64>>> {
    match obj.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Array(items)) => items
            .iter()
            .enumerate()
            .map(|(i, x)| x.as_f64().with_context(|| format!("\"{key}\"[{i}] is not a number")))
            .collect::<Result<Vec<_>>>()
            .map(Some),
        Some(_) => bail!("\"{key}\" must be an array of numbers"),
    }
}

/// An `n x n` matrix as nested arrays, row-major.
fn matrix(v: &Value, n: usize) -> Result<Vec<f64>> {
    let rows = v.as_array().context("must be an array of rows")?;
    if rows.len() != n {
        bail!("has {} rows, the state {n} dimensions", rows.len());
    }
    let mut out = Vec::with_capacity(n * n);
    for (i, r) in rows.iter().enumerate() {
        let r = r.as_array().with_context(|| format!("row {i} is not an array"))?;
        if r.len() != n {
            bail!("row {i} has {} entries, expected {n}", r.len());
        }
        for (j, x) in r.iter().enumerate() {
            out.push(x.as_f64().with_context(|| format!("[{i}][{j}] is not a number"))?);
        }
    }
    Ok(out)
}
