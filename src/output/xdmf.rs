//! XDMF 3 sidecar for an HDF5 dump, so ParaView can open the particles as a time series.
//!
//! The sidecar holds only light data: one `Polyvertex` grid per frame whose geometry and
//! attributes point into the `.h5` next to it by relative name (the two files move together).

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use crate::scene::DumpField;

/// What the sidecar needs to know about one written frame.
#[derive(Clone, Debug)]
pub struct FrameEntry {
    /// Group name under `/frames`, e.g. `000003`.
    pub group: String,
    pub time: f64,
    pub count: usize,
    /// The frame has member spheres of clumps (then their `body` id is an attribute too).
    pub bodies: bool,
}

/// How a field is described to XDMF: (number type, precision in bytes, components).
fn layout(field: DumpField) -> (&'static str, u8, usize) {
    match field {
        DumpField::Id => ("UInt", 8, 1),
        DumpField::Template => ("UInt", 2, 1),
        DumpField::Radius => ("Float", 8, 1),
        DumpField::Position
        | DumpField::Velocity
        | DumpField::AngularVelocity
        | DumpField::Force => ("Float", 8, 3),
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn data_item(out: &mut String, h5_name: &str, group: &str, field: DumpField, count: usize) {
    let (number, precision, components) = layout(field);
    let dims = if components == 1 {
        count.to_string()
    } else {
        format!("{count} {components}")
    };
    let _ = writeln!(
        out,
        "          <DataItem Dimensions=\"{dims}\" NumberType=\"{number}\" Precision=\"{precision}\" \
         Format=\"HDF\">{h5_name}:/frames/{group}/{}</DataItem>",
        field.name()
    );
}

/// The sidecar text for `frames` of the dump file named `h5_name` (relative to the sidecar).
/// Geometry comes from `position`, every other written field becomes a node attribute.
pub fn render(h5_name: &str, fields: &[DumpField], frames: &[FrameEntry]) -> String {
    let h5_name = escape(h5_name);
    let mut out = String::from(
        "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n    \
         <Grid Name=\"frames\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
    );
    for frame in frames {
        let (group, n) = (&frame.group, frame.count);
        let _ = writeln!(out, "      <Grid Name=\"{group}\" GridType=\"Uniform\">");
        // `{:?}` keeps full f64 precision and always prints a decimal point.
        let _ = writeln!(out, "        <Time Value=\"{:?}\"/>", frame.time);
        let _ = writeln!(
            out,
            "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\"/>"
        );
        out.push_str("        <Geometry GeometryType=\"XYZ\">\n");
        data_item(&mut out, &h5_name, group, DumpField::Position, n);
        out.push_str("        </Geometry>\n");
        for &field in fields.iter().filter(|f| **f != DumpField::Position) {
            let kind = if layout(field).2 == 1 {
                "Scalar"
            } else {
                "Vector"
            };
            let _ = writeln!(
                out,
                "        <Attribute Name=\"{}\" AttributeType=\"{kind}\" Center=\"Node\">",
                field.name()
            );
            data_item(&mut out, &h5_name, group, field, n);
            out.push_str("        </Attribute>\n");
        }
        if frame.bodies {
            // The grid's points are the member spheres; `body` groups them into clumps.
            let _ = writeln!(
                out,
                "        <Attribute Name=\"body\" AttributeType=\"Scalar\" Center=\"Node\">\n          \
                 <DataItem Dimensions=\"{n}\" NumberType=\"UInt\" Precision=\"8\" Format=\"HDF\">{h5_name}:/frames/{group}/body</DataItem>\n        \
                 </Attribute>"
            );
        }
        out.push_str("      </Grid>\n");
    }
    out.push_str("    </Grid>\n  </Domain>\n</Xdmf>\n");
    out
}

/// Replaces `path` with `text` through a temporary file and a rename, so a reader (or a
/// killed run) never sees a half-written sidecar.
pub fn write_atomic(path: &Path, text: &str) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}
