//! STL surfaces (binary or ASCII) with a signed-distance query: brute force over the triangles with an
//! axis-aligned bounding-box prefilter; closest point on a triangle after Ericson (2005), *Real-Time Collision
//! Detection* §5.1.5. The sign is that of (x − p)·n of the closest triangle's winding normal n (right-hand rule;
//! facets must wind so n points into the free space); the contact normal is ±(x − p)/|x − p|.
use crate::dem::vec3::Vec3;

#[derive(Debug, thiserror::Error)]
pub enum StlError {
    #[error("cannot read STL file {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("STL {path}: {problem}")]
    Malformed { path: String, problem: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    pub tris: Vec<[Vec3; 3]>,
    normals: Vec<Vec3>,
    boxes: Vec<(Vec3, Vec3)>,
}

/// Whether `x` lies within `lim` of the axis-aligned box [lo, hi].
fn within(x: Vec3, lo: &Vec3, hi: &Vec3, lim: f64) -> bool {
    x.x >= lo.x - lim
        && x.x <= hi.x + lim
        && x.y >= lo.y - lim
        && x.y <= hi.y + lim
        && x.z >= lo.z - lim
        && x.z <= hi.z + lim
}

fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

impl TriMesh {
    pub fn from_triangles(tris: Vec<[Vec3; 3]>) -> Self {
        let normals = tris
            .iter()
            .map(|[a, b, c]| {
                let n = (*b - *a).cross(*c - *a);
                let l = n.norm();
                if l > 0.0 { n / l } else { Vec3::ZERO }
            })
            .collect();
        let boxes = tris
            .iter()
            .map(|t| {
                let lo = Vec3::new(
                    t[0].x.min(t[1].x).min(t[2].x),
                    t[0].y.min(t[1].y).min(t[2].y),
                    t[0].z.min(t[1].z).min(t[2].z),
                );
                let hi = Vec3::new(
                    t[0].x.max(t[1].x).max(t[2].x),
                    t[0].y.max(t[1].y).max(t[2].y),
                    t[0].z.max(t[1].z).max(t[2].z),
                );
                (lo, hi)
            })
            .collect();
        Self { tris, normals, boxes }
    }

    /// Parses binary or ASCII STL bytes.
    pub fn parse(bytes: &[u8], path: &str) -> Result<Self, StlError> {
        let bad = |problem: String| StlError::Malformed {
            path: path.to_string(),
            problem,
        };
        if bytes.len() >= 84 {
            let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
            if bytes.len() == 84 + 50 * n {
                let f = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64;
                let v = |o: usize| Vec3::new(f(o), f(o + 4), f(o + 8));
                let tris = (0..n)
                    .map(|k| {
                        let o = 84 + 50 * k + 12;
                        [v(o), v(o + 12), v(o + 24)]
                    })
                    .collect();
                return Ok(Self::from_triangles(tris));
            }
        }
        let text = std::str::from_utf8(bytes).map_err(|_| bad("neither binary STL nor UTF-8 ASCII STL".into()))?;
        let mut verts = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            if it.next() == Some("vertex") {
                let mut c = [0.0; 3];
                for x in &mut c {
                    *x = it
                        .next()
                        .and_then(|s| s.parse::<f64>().ok())
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| bad(format!("line {}: bad vertex", ln + 1)))?;
                }
                verts.push(Vec3::from_array(c));
            }
        }
        if verts.is_empty() || verts.len() % 3 != 0 {
            return Err(bad(format!("{} vertices is not a positive multiple of 3", verts.len())));
        }
        Ok(Self::from_triangles(
            verts.chunks(3).map(|t| [t[0], t[1], t[2]]).collect(),
        ))
    }

    pub fn read(path: &str) -> Result<Self, StlError> {
        let bytes = std::fs::read(path).map_err(|source| StlError::Read {
            path: path.to_string(),
            source,
        })?;
        Self::parse(&bytes, path)
    }

    /// Binary STL bytes of this mesh (f32 coordinates).
    pub fn to_binary(&self) -> Vec<u8> {
        let mut out = vec![0u8; 80];
        out.extend_from_slice(&(self.tris.len() as u32).to_le_bytes());
        for (t, n) in self.tris.iter().zip(&self.normals) {
            for v in std::iter::once(n).chain(t.iter()) {
                for c in v.to_array() {
                    out.extend_from_slice(&(c as f32).to_le_bytes());
                }
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    /// Signed distance (positive on the normal side) and the unit normal into the free space, for surfaces
    /// within `reach` of `x`; `None` otherwise.
    pub fn signed_distance(&self, x: Vec3, reach: f64) -> Option<(f64, Vec3)> {
        let mut best: Option<(f64, usize, Vec3)> = None;
        for (k, (lo, hi)) in self.boxes.iter().enumerate() {
            let lim = best.map_or(reach, |b| b.0.min(reach));
            if !within(x, lo, hi, lim) {
                continue;
            }
            let [a, b, c] = self.tris[k];
            let p = closest_on_triangle(x, a, b, c);
            let d = (x - p).norm();
            if d <= lim && best.is_none_or(|bb| d < bb.0) {
                best = Some((d, k, p));
            }
        }
        let (d, k, p) = best?;
        // At an edge or vertex the closest point is shared by several triangles, whose own normals can disagree
        // on the side (a sharp ridge seen from beside its tip): the sign then comes from the sum of their normals,
        // the pseudo-normal of Bærentzen & Aanæs (2005), IEEE TVCG 11(3), here unweighted (exact at edges).
        let eps = 1e-15 + 1e-9 * d;
        let mut pseudo = Vec3::ZERO;
        for (q, (lo, hi)) in self.boxes.iter().enumerate() {
            let lim = d + eps;
            if !within(x, lo, hi, lim) {
                continue;
            }
            let [a, b, c] = self.tris[q];
            if ((x - closest_on_triangle(x, a, b, c)).norm() - d).abs() <= eps {
                pseudo += self.normals[q];
            }
        }
        let side = if pseudo.norm2() > 0.0 { pseudo } else { self.normals[k] };
        let s = if (x - p).dot(side) >= 0.0 { 1.0 } else { -1.0 };
        let n = if d > 0.0 { (x - p) * (s / d) } else { self.normals[k] };
        Some((s * d, n))
    }
}
