//! Residence times of the PBM compartments from the DEM's axial transport (model.md §4.1, issue 8): the
//! particle-weighted mean axial velocity v̄_z of the screw elements of each type in `dem_elements`, and
//! τ_c = length_c / v̄_z for compartments of that element type.
use super::CouplingError;
use crate::events::ElementKind;
use crate::io::Column;
use crate::io::TableData;
use crate::pbm::PbmConfig;

/// Residence times of the compartments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum ResidenceSource {
    /// `compartments[k].residence_time_s` as configured.
    #[default]
    Config,
    /// From the DEM's axial transport (model.md §4.1): τ_c = length_m / v̄_z of the DEM's screw elements of the
    /// compartment's type (particle-weighted mean axial velocity in `dem_elements`), re-read after every refresh.
    /// Compartments with `element = "any"` or `length_m = 0` keep their configured value.
    Dem,
}

/// Particle-weighted mean axial velocity v̄_z per element kind from a DEM run's `dem_elements` (empty for scenes
/// without screw elements).
pub fn axial_velocities(elements: &TableData) -> Vec<(ElementKind, f64)> {
    let (Some(kind), Some(n), Some(v)) = (
        elements.col("kind").and_then(Column::as_str),
        elements.col("mean_particles").and_then(Column::as_f64),
        elements.col("mean_axial_velocity_m_s").and_then(Column::as_f64),
    ) else {
        return Vec::new();
    };
    let mut out: Vec<(ElementKind, f64, f64)> = Vec::new();
    for ((k, n), v) in kind.iter().zip(n).zip(v) {
        let Some(k) = ElementKind::parse(k) else { continue };
        match out.iter_mut().find(|(kk, _, _)| *kk == k) {
            Some(e) => {
                e.1 += n;
                e.2 += n * v;
            }
            None => out.push((k, *n, n * v)),
        }
    }
    out.into_iter()
        .map(|(k, n, nv)| (k, if n > 0.0 { nv / n } else { 0.0 }))
        .collect()
}

/// τ_c = length / v̄_z for compartments of a screw element type with a length (`residence = { model = "dem" }`).
pub fn residence_from_dem(pbm: &mut PbmConfig, axial: &[(ElementKind, f64)]) -> Result<(), CouplingError> {
    for (k, c) in pbm.compartments.iter_mut().enumerate() {
        let Some(kind) = c.element.kind() else { continue };
        if c.length_m <= 0.0 {
            continue;
        }
        let v = axial.iter().find(|(k, _)| *k == kind).map(|(_, v)| *v).ok_or_else(|| {
            CouplingError::ResidenceNoElement {
                compartment: k,
                element: kind,
            }
        })?;
        if v.is_nan() || v <= 0.0 {
            return Err(CouplingError::ResidenceNoTransport {
                compartment: k,
                element: kind,
                velocity_m_s: v,
            });
        }
        c.residence_time_s = c.length_m / v;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::{CompartmentConfig, CompartmentElement};

    #[test]
    fn residence_time_is_length_over_the_axial_velocity_of_the_element_type() {
        let mut pbm = PbmConfig {
            compartments: vec![
                CompartmentConfig {
                    element: CompartmentElement::Conveying,
                    length_m: 0.05,
                    ..CompartmentConfig::default()
                },
                CompartmentConfig {
                    element: CompartmentElement::Kneading,
                    length_m: 0.02,
                    ..CompartmentConfig::default()
                },
                CompartmentConfig {
                    residence_time_s: 3.0,
                    ..CompartmentConfig::default()
                },
            ],
            ..PbmConfig::default()
        };
        let axial = vec![(ElementKind::Conveying, 0.025), (ElementKind::Kneading, 0.004)];
        residence_from_dem(&mut pbm, &axial).expect("residence");
        let tau: Vec<f64> = pbm.compartments.iter().map(|c| c.residence_time_s).collect();
        assert!(
            (tau[0] - 2.0).abs() < 1e-12 && (tau[1] - 5.0).abs() < 1e-12 && tau[2] == 3.0,
            "{tau:?}"
        );
        // Backflow gives a clear error instead of a negative residence time.
        let err = residence_from_dem(
            &mut pbm,
            &[(ElementKind::Conveying, 0.01), (ElementKind::Kneading, -0.001)],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("compartments[1]") && err.contains("no net"), "{err}");
    }
}
