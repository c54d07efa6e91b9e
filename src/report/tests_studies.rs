use super::*;

#[test]
fn stiff_section_states_the_measured_step_ratio() {
    // Case a: both complete, RK23 needs 4× the BDF steps; case b: RK23 hits its limit (1000 vs 10 steps).
    let t = TableData::named(
        &crate::pbm::STIFF_CASES,
        vec![
            (
                "case",
                Column::Str(vec!["a".into(), "a".into(), "b".into(), "b".into()]),
            ),
            (
                "method",
                Column::Str(
                    ["bdf", "explicit_rk23", "bdf", "explicit_rk23"]
                        .map(String::from)
                        .to_vec(),
                ),
            ),
            ("finite", Column::Bool(vec![true, true, true, false])),
            ("non_negative", Column::Bool(vec![true, true, true, false])),
            ("number_error", Column::F64(vec![1e-14, 2e-15, 3e-14, f64::NAN])),
            ("solid_error", Column::F64(vec![0.0; 4])),
            ("liquid_error", Column::F64(vec![0.0; 4])),
            ("gas_error", Column::F64(vec![0.0; 4])),
            ("steps", Column::U64(vec![100, 400, 10, 1000])),
            ("rejections", Column::U64(vec![1, 0, 0, 0])),
            ("run_time_s", Column::F64(vec![0.1, 0.2, 0.01, 1.0])),
            ("completed", Column::Bool(vec![true, true, true, false])),
        ],
    )
    .expect("the writer names every schema column once");
    let s = stiff_cases("stiff", &t).unwrap();
    assert!(
        s.markdown.contains("on the 1 cases both complete: 4.000 to 4.000"),
        "{}",
        s.markdown
    );
    assert!(s.markdown.contains("step ratio above 100.0"), "{}", s.markdown);
    assert!(
        s.markdown.contains("| 1 a | yes/yes/yes | 1.000e-14 | 100 | 1 |"),
        "{}",
        s.markdown
    );
    assert_eq!(s.files.len(), 1);
    assert!(String::from_utf8_lossy(&s.files[0].1).contains("<svg"));
}

#[test]
fn sensitivities_get_a_tornado_chart_with_one_row_per_factor_level() {
    use crate::io::Column::*;
    let schema = &crate::studies::sensitivities::SENSITIVITIES;
    let n = 2;
    let cols: Vec<Column> = schema
        .columns
        .iter()
        .map(|c| match (c.name, c.dtype) {
            ("factor", _) => Str(vec!["liquid_to_solid".into(), "pore_saturation".into()]),
            ("hypothesis", _) => Str(vec!["H2".into(), "H4".into()]),
            ("d50_base_m", _) => F64(vec![1e-3; n]),
            ("d50_low_m", _) => F64(vec![0.9e-3, 1.1e-3]),
            ("d50_high_m", _) => F64(vec![1.3e-3, 0.8e-3]),
            (_, crate::core::schema::DType::Utf8) => Str(vec![String::new(); n]),
            (_, crate::core::schema::DType::Float64) => F64(vec![0.5; n]),
            (_, crate::core::schema::DType::Boolean) => Bool(vec![false; n]),
            (_, crate::core::schema::DType::UInt32) => U32(vec![0; n]),
            (_, crate::core::schema::DType::UInt64) => U64(vec![0; n]),
            (_, crate::core::schema::DType::Int64) => I64(vec![0; n]),
        })
        .collect();
    let t = TableData::new(schema, cols);
    let s = sensitivities("sens", &t, 20).unwrap();
    let svg = String::from_utf8(s.files[0].1.clone()).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect();
    // Largest range (L/S: −10 % … +30 %) on top, so drawn last; both factors named; x ticks in percent.
    assert!(
        texts
            .iter()
            .any(|x| x.starts_with("liquid_to_solid") && x.ends_with("(H2)")),
        "{texts:?}"
    );
    assert!(texts.iter().any(|x| x.starts_with("pore_saturation")), "{texts:?}");
    assert!(
        texts.iter().any(|x| x == "20") && texts.iter().any(|x| x == "-10"),
        "{texts:?}"
    );
    assert!(doc.descendants().filter(|n| n.has_tag_name("rect")).count() >= 4 + 2);
}

#[test]
fn seed_mean_standard_error_spans_each_reference_and_its_seed_rows() {
    let factor: Vec<String> = [
        "reference",
        "reference_seed",
        "reference_seed",
        "variation",
        "library_refresh",
        "reference",
        "variation",
    ]
    .map(String::from)
    .to_vec();
    let e = [0.01, 0.02, 0.02, 0.5, 0.04, 0.0, 0.1];
    let se = seed_mean_standard_errors(&factor, &e);
    // Three runs: √((1 + 4 + 4)e-4 / 6); the second reference has no seed rows.
    assert_eq!(se.len(), 1);
    assert_eq!((se[0].0, se[0].1), (0, 3));
    assert!((se[0].2 - (9e-4f64 / 6.0).sqrt()).abs() < 1e-15, "{se:?}");
    let run: Vec<String> = factor.iter().enumerate().map(|(k, f)| format!("{f} {k}")).collect();
    let errs = [&e[..]; 5];
    let text = seed_mean_uncertainty(&run, &factor, &errs);
    assert!(
        text.contains("**reference 0**: standard error of the seed mean 1.225 % on d50"),
        "{text}"
    );
    assert!(
        text.contains("library refresh 4.000 % on d50 (3.266 standard errors)"),
        "{text}"
    );
}
