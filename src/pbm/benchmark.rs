pub struct BenchmarkCase;
pub struct BenchmarkConfig;
pub fn run_benchmarks() {}
