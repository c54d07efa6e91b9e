//! `test_values`: a small diagnostic stage for exercising the runner (caching, `--target`, interruption) without
//! physics. It writes `test_values` with `rows` rows, `value_k = value + Σ(input values) + k`, optionally sleeping
//! first (so tests can kill a build mid-stage) or failing on request.
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::{DType::*, TableSchema, col};
use crate::core::validate::{ConfigIssue, Validator};
use crate::io::{Column, TableData, read_table};
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use serde::{Deserialize, Serialize};

pub static TEST_VALUES: TableSchema = TableSchema {
    name: "test_values",
    version: 1,
    description: "Rows written by the diagnostic test_values stage.",
    columns: &[
        col("index", UInt64, "", "row index"),
        col("value", Float64, "1", "value + sum of input values + index"),
    ],
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TestValuesParams {
    /// Rows to write (1 … 10 000 000).
    pub rows: u64,
    pub value: f64,
    /// Seconds to sleep before writing (0 … 600).
    pub sleep_s: f64,
    /// Fail instead of writing (tests of error handling).
    pub fail: bool,
}

impl Default for TestValuesParams {
    fn default() -> Self {
        Self {
            rows: 10,
            value: 0.0,
            sleep_s: 0.0,
            fail: false,
        }
    }
}

impl TestValuesParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        v.count("rows", self.rows, 1, 10_000_000);
        v.range("value", self.value, -1e12, 1e12);
        v.range("sleep_s", self.sleep_s, 0.0, 600.0);
        v.finish()
    }
}

impl CacheKey for TestValuesParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            rows,
            value,
            sleep_s,
            fail,
        } = self;
        h.field("rows", rows)
            .field("value", value)
            .field("sleep_s", sleep_s)
            .field("fail", fail);
    }
}

pub fn run(p: &TestValuesParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let mut input_sum = 0.0;
    for input in ctx.inputs {
        let t = read_table(&input.table_path(TEST_VALUES.name)?, &TEST_VALUES)?;
        input_sum += t
            .col("value")
            .and_then(Column::as_f64)
            .map_or(0.0, |v| v.iter().sum::<f64>());
    }
    let steps = (p.sleep_s / 0.01).ceil() as u64;
    for k in 0..steps {
        std::thread::sleep(std::time::Duration::from_millis(10));
        (ctx.progress)((k + 1) as f64 / steps as f64);
    }
    if p.fail {
        return Err(StageError::Requested(format!("stage `{}` has fail = true", ctx.stage)));
    }
    let base = p.value + input_sum;
    let data = TableData::named(
        &TEST_VALUES,
        vec![
            ("index", Column::U64((0..p.rows).collect())),
            ("value", Column::F64((0..p.rows).map(|k| base + k as f64).collect())),
        ],
    )
    .expect("the writer names every schema column once");
    let table = ctx.write(&data)?;
    Ok(StageOutputs {
        tables: vec![table],
        files: vec![],
        stats: serde_json::json!({ "input_sum": input_sum }),
        nested: vec![],
    })
}

/// `test_values`: diagnostic stage for runner tests.
pub struct TestValuesStage;

impl crate::pipeline::stage::Stage for TestValuesStage {
    const KIND: &'static str = "test_values";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "diagnostic stage for runner tests -> test_values";
    type Params = TestValuesParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&TEST_VALUES]
    }
    fn validate(p: &TestValuesParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &TestValuesParams, kinds: &[&str]) -> Result<(), String> {
        match kinds.iter().find(|k| **k != "test_values") {
            Some(k) => Err(format!("test_values stages read only test_values stages, not `{k}`")),
            None => Ok(()),
        }
    }
    fn run(p: &TestValuesParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
