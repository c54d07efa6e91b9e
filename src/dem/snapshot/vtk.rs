//! VTK XML text (ParaView opens it without plugins): PolyData `.vtp` pieces with ASCII `DataArray`s and the
//! `.pvd` collection that plays a run as an animation (VTK file formats, "XML File Formats", Kitware).
//!
//! Files per snapshot: `particles_<step>.vtp` (one vertex cell per particle; point arrays `id`, `radius`,
//! `velocity` (3 components), `surface_liquid`, `bridge_liquid`, `bridge_count`, `porosity`, `size_class`) and
//! `bridges_<step>.vtp` (two points per bridge — x_i and the minimum image of x_j, so bridges across a periodic
//! face stay short — one line cell each, cell arrays `volume` and `force`). Floats use Rust's shortest
//! round-trip `{:e}` form, so a value read back is bit-identical.
use std::fmt::Write as _;

use super::Frame;

/// Values of one data array.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    F64(Vec<f64>),
    I64(Vec<i64>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::I64(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A named array with `components` values per tuple.
#[derive(Debug, Clone, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Values,
}

impl DataArray {
    pub fn f64(name: &str, values: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            components: 1,
            values: Values::F64(values),
        }
    }
    pub fn vec3(name: &str, values: &[[f64; 3]]) -> Self {
        Self {
            name: name.into(),
            components: 3,
            values: Values::F64(values.iter().flatten().copied().collect()),
        }
    }
    pub fn int(name: &str, values: impl IntoIterator<Item = i64>) -> Self {
        Self {
            name: name.into(),
            components: 1,
            values: Values::I64(values.into_iter().collect()),
        }
    }
}

/// Kind of the cells of a piece (one kind per file keeps the cell-data order trivial).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellKind {
    Verts,
    Lines,
    Polys,
}

impl CellKind {
    fn tag(self) -> &'static str {
        match self {
            CellKind::Verts => "Verts",
            CellKind::Lines => "Lines",
            CellKind::Polys => "Polys",
        }
    }
}

/// One PolyData piece.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyData {
    pub time: f64,
    pub points: Vec<[f64; 3]>,
    pub kind: CellKind,
    /// Point ids of each cell.
    pub cells: Vec<Vec<usize>>,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
}

fn write_values(s: &mut String, v: &Values) {
    let mut line = 0;
    let mut sep = |s: &mut String| {
        line += 1;
        s.push(if line % 12 == 0 { '\n' } else { ' ' });
    };
    match v {
        Values::F64(xs) => xs.iter().for_each(|x| {
            let _ = write!(s, "{x:e}");
            sep(s);
        }),
        Values::I64(xs) => xs.iter().for_each(|x| {
            let _ = write!(s, "{x}");
            sep(s);
        }),
    }
}

fn write_array(s: &mut String, a: &DataArray, indent: &str) {
    let ty = match a.values {
        Values::F64(_) => "Float64",
        Values::I64(_) => "Int64",
    };
    let _ = write!(s, "{indent}<DataArray type=\"{ty}\" Name=\"{}\"", a.name);
    if a.components != 1 {
        let _ = write!(s, " NumberOfComponents=\"{}\"", a.components);
    }
    s.push_str(" format=\"ascii\">\n");
    write_values(s, &a.values);
    let _ = writeln!(s, "\n{indent}</DataArray>");
}

impl PolyData {
    /// The `.vtp` document.
    pub fn to_xml(&self) -> String {
        let mut s = String::with_capacity(64 * (self.points.len() + self.cells.len()) + 512);
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str("<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n");
        s.push_str("<FieldData>\n");
        let _ = writeln!(
            s,
            "<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{:e}</DataArray>",
            self.time
        );
        s.push_str("</FieldData>\n");
        let n = |k: CellKind| if self.kind == k { self.cells.len() } else { 0 };
        let _ = writeln!(
            s,
            "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" \
             NumberOfPolys=\"{}\">",
            self.points.len(),
            n(CellKind::Verts),
            n(CellKind::Lines),
            n(CellKind::Polys)
        );
        s.push_str("<PointData>\n");
        self.point_data.iter().for_each(|a| write_array(&mut s, a, "  "));
        s.push_str("</PointData>\n<CellData>\n");
        self.cell_data.iter().for_each(|a| write_array(&mut s, a, "  "));
        s.push_str("</CellData>\n<Points>\n");
        write_array(&mut s, &DataArray::vec3("Points", &self.points), "  ");
        let _ = writeln!(s, "</Points>\n<{}>", self.kind.tag());
        let conn = self.cells.iter().flatten().map(|&i| i as i64);
        write_array(&mut s, &DataArray::int("connectivity", conn), "  ");
        let offsets = self.cells.iter().scan(0i64, |o, c| {
            *o += c.len() as i64;
            Some(*o)
        });
        write_array(&mut s, &DataArray::int("offsets", offsets), "  ");
        let _ = writeln!(s, "</{}>\n</Piece>\n</PolyData>\n</VTKFile>", self.kind.tag());
        s
    }
}

/// Particles of `f` as points with one vertex cell each.
pub fn particles(f: &Frame) -> PolyData {
    let n = f.len();
    PolyData {
        time: f.time,
        points: f.x.clone(),
        kind: CellKind::Verts,
        cells: (0..n).map(|i| vec![i]).collect(),
        point_data: vec![
            DataArray::int("id", f.id.iter().map(|&i| i as i64)),
            DataArray::f64("radius", f.radius.clone()),
            DataArray::vec3("velocity", &f.v),
            DataArray::f64("surface_liquid", f.liquid.clone()),
            DataArray::f64("bridge_liquid", f.bridge_liquid.clone()),
            DataArray::int("bridge_count", f.bridge_count.iter().map(|&c| c as i64)),
            DataArray::f64("porosity", f.porosity.clone()),
            DataArray::int("size_class", f.size_class.iter().map(|&c| c as i64)),
        ],
        cell_data: vec![],
    }
}

/// Liquid bridges of `f` as line cells (two own points each).
pub fn bridges(f: &Frame) -> PolyData {
    PolyData {
        time: f.time,
        points: f.bridges.iter().flat_map(|b| b.ends).collect(),
        kind: CellKind::Lines,
        cells: (0..f.bridges.len()).map(|k| vec![2 * k, 2 * k + 1]).collect(),
        point_data: vec![],
        cell_data: vec![
            DataArray::f64("volume", f.bridges.iter().map(|b| b.volume).collect()),
            DataArray::f64("force", f.bridges.iter().map(|b| b.force).collect()),
            DataArray::int("particle_i", f.bridges.iter().map(|b| f.id[b.i] as i64)),
            DataArray::int("particle_j", f.bridges.iter().map(|b| f.id[b.j] as i64)),
        ],
    }
}

/// A `.pvd` collection: one `DataSet` per (time, file), in the given order.
pub fn collection(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
         <Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(
            s,
            "  <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{file}\"/>"
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}
