pub struct StiffConfig;
pub fn run_stiff_cases() {}
