//! Triangle meshes for mesh walls: STL reading (ASCII and binary) and writing, rigid
//! transforms, topology checks, and generated meshes (screen, rectangle, cylinder shell, box).

use super::Aabb;
use super::clump::Mat3;
use crate::math::{Real, Vec3};
use std::collections::HashMap;
use std::fmt::Write as _;

/// A triangle mesh with shared vertices. Triangles list vertex indices counter-clockwise
/// seen from the side their normal `(b - a) x (c - a)` points to (the STL convention).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Zero-area triangles dropped when the mesh was built from separate triangles (STL);
    /// [`check`] reports it.
    pub degenerate_dropped: usize,
}

/// An STL file that cannot be read. ASCII errors start with "line L, column C:" (1-based,
/// columns in characters).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}: {message}")]
pub struct StlError {
    pub file: String,
    pub message: String,
}

/// Relative tolerance (of the mesh size) under which vertices are welded.
const WELD_TOL: Real = 1e-9;
/// Twice a triangle's area below this times the squared mesh size counts as zero.
const AREA_TOL: Real = 1e-12;

impl Mesh {
    /// Build from separate triangles (as STL stores them): weld vertices closer than 1e-9
    /// of the bounding-box diagonal (first occurrence wins, so the order is deterministic),
    /// keep each triangle's orientation, drop zero-area triangles (counted).
    pub fn from_triangles(soup: &[[Vec3; 3]]) -> Mesh {
        let mut mesh = Mesh::default();
        let Some(bbox) = bounds(soup.iter().flatten()) else {
            return mesh;
        };
        let size = (bbox.hi - bbox.lo).norm();
        let tol = WELD_TOL * size;
        // Cells of side `tol`: a vertex within `tol` is in one of the 27 neighbouring cells.
        let inv = if tol > 0.0 { 1.0 / tol } else { 0.0 };
        let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        let mut weld = |p: Vec3, verts: &mut Vec<Vec3>| -> u32 {
            let q = (p - bbox.lo) * inv;
            let key = [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64];
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let k = [key[0] + dx, key[1] + dy, key[2] + dz];
                        let near = cells.get(&k).and_then(|ids| {
                            ids.iter().find(|&&i| (verts[i as usize] - p).norm() <= tol)
                        });
                        if let Some(&i) = near {
                            return i;
                        }
                    }
                }
            }
            let i = verts.len() as u32;
            verts.push(p);
            cells.entry(key).or_default().push(i);
            i
        };
        for t in soup {
            let ids = t.map(|p| weld(p, &mut mesh.vertices));
            let [a, b, c] = ids.map(|i| mesh.vertices[i as usize]);
            let distinct = ids[0] != ids[1] && ids[1] != ids[2] && ids[2] != ids[0];
            if distinct && (b - a).cross(&(c - a)).norm() > AREA_TOL * size * size {
                mesh.triangles.push(ids);
            } else {
                mesh.degenerate_dropped += 1;
            }
        }
        // Vertices only used by dropped triangles stay; they are harmless and rare.
        mesh
    }

    /// Bounding box of the vertices (`None` for an empty mesh).
    pub fn aabb(&self) -> Option<Aabb> {
        bounds(self.vertices.iter())
    }

    /// The mesh scaled by `scale` about the origin, then rotated by `rotation` (an
    /// orthonormal matrix, e.g. from [`axis_angle`]), then translated by `translation`:
    /// `x' = R (s x) + t`. A mirroring transform (`s det R < 0`) reverses every triangle so
    /// that normals keep pointing to the same side of the surface.
    pub fn transformed(&self, scale: Real, rotation: &Mat3, translation: Vec3) -> Mesh {
        let flip = scale * rotation.determinant() < 0.0;
        Mesh {
            vertices: self
                .vertices
                .iter()
                .map(|v| rotation * (scale * v) + translation)
                .collect(),
            triangles: self
                .triangles
                .iter()
                .map(|&[a, b, c]| if flip { [a, c, b] } else { [a, b, c] })
                .collect(),
            degenerate_dropped: self.degenerate_dropped,
        }
    }

    /// Append `other` (its vertices are not welded to ours).
    pub fn append(&mut self, other: &Mesh) {
        let off = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + off)));
        self.degenerate_dropped += other.degenerate_dropped;
    }

    /// Unit normal of triangle `t` from its winding (zero for a degenerate triangle).
    pub fn normal(&self, t: usize) -> Vec3 {
        let [a, b, c] = self.triangles[t].map(|i| self.vertices[i as usize]);
        (b - a)
            .cross(&(c - a))
            .try_normalize(0.0)
            .unwrap_or_default()
    }
}

/// Rotation matrix of `angle` radians about `axis` (right-handed; `axis` need not be unit).
pub fn axis_angle(axis: Vec3, angle: Real) -> Mat3 {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).into_inner()
}

fn bounds<'a>(mut points: impl Iterator<Item = &'a Vec3>) -> Option<Aabb> {
    let first = *points.next()?;
    Some(points.fold(
        Aabb {
            lo: first,
            hi: first,
        },
        |b, p| Aabb {
            lo: b.lo.inf(p),
            hi: b.hi.sup(p),
        },
    ))
}

/// Read an ASCII or binary STL. A file is binary when its size is exactly 84 + 50 n for
/// the triangle count n in its header (binary files may start with "solid" too), ASCII
/// when it starts with `solid` and holds no NUL byte, else a binary file of the wrong size.
pub fn read_stl(bytes: &[u8], file_name: &str) -> Result<Mesh, StlError> {
    let fail = |message: String| StlError {
        file: file_name.to_string(),
        message,
    };
    if bytes.is_empty() {
        return Err(fail("empty file".into()));
    }
    let count =
        (bytes.len() >= 84).then(|| u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as u64);
    let binary_size = count.map(|n| 84 + 50 * n);
    let text_start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .map(|i| &bytes[i..]);
    let says_solid =
        text_start.is_some_and(|s| s.len() >= 5 && s[..5].eq_ignore_ascii_case(b"solid"));
    let soup = if binary_size != Some(bytes.len() as u64) && says_solid && !bytes.contains(&0) {
        read_ascii(&String::from_utf8_lossy(bytes)).map_err(fail)?
    } else {
        let (Some(n), Some(size)) = (count, binary_size) else {
            return Err(fail(format!(
                "not an STL file: it does not start with `solid` and its {} bytes are fewer \
                 than a binary STL header (84 bytes)",
                bytes.len()
            )));
        };
        if size != bytes.len() as u64 {
            let what = if (bytes.len() as u64) < size {
                "truncated binary STL"
            } else {
                "binary STL with trailing data"
            };
            return Err(fail(format!(
                "{what}: header says {n} triangles ({size} bytes), file has {} bytes",
                bytes.len()
            )));
        }
        read_binary(&bytes[84..]).map_err(fail)?
    };
    if soup.is_empty() {
        return Err(fail("the STL holds no triangles".into()));
    }
    let mesh = Mesh::from_triangles(&soup);
    if mesh.triangles.is_empty() {
        return Err(fail(format!(
            "all {} triangles have zero area",
            mesh.degenerate_dropped
        )));
    }
    Ok(mesh)
}

fn read_binary(body: &[u8]) -> Result<Vec<[Vec3; 3]>, String> {
    let mut soup = Vec::with_capacity(body.len() / 50);
    for (t, rec) in body.chunks_exact(50).enumerate() {
        let f = |k: usize| f32::from_le_bytes(rec[4 * k..4 * k + 4].try_into().unwrap()) as Real;
        // Floats 0..3 are the stored normal, ignored: orientation comes from the winding.
        let tri: [Vec3; 3] =
            std::array::from_fn(|v| Vec3::new(f(3 + 3 * v), f(4 + 3 * v), f(5 + 3 * v)));
        if tri.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(format!(
                "triangle {}: a vertex coordinate is not finite",
                t + 1
            ));
        }
        soup.push(tri);
    }
    Ok(soup)
}

/// Whitespace-separated words with their 1-based line and column.
struct Words<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    /// Remaining words of the current line.
    cur: Vec<(usize, &'a str)>,
    line: usize,
    /// Where the end of file is (line, column).
    end: (usize, usize),
}

impl<'a> Words<'a> {
    fn new(text: &'a str) -> Self {
        Words {
            lines: text.lines().enumerate(),
            cur: Vec::new(),
            line: 0,
            end: (1, 1),
        }
    }

    fn next(&mut self) -> Option<(usize, usize, &'a str)> {
        while self.cur.is_empty() {
            let (n, raw) = self.lines.next()?;
            self.line = n + 1;
            self.end = (self.line, raw.chars().count() + 1);
            let mut col = 0;
            let mut start = None;
            for (byte, ch) in raw.char_indices().chain([(raw.len(), ' ')]) {
                col += 1;
                match (ch.is_whitespace(), start) {
                    (true, Some((b, c))) => {
                        self.cur.push((c, &raw[b..byte]));
                        start = None;
                    }
                    (false, None) => start = Some((byte, col)),
                    _ => {}
                }
            }
            self.cur.reverse();
        }
        let (col, w) = self.cur.pop()?;
        Some((self.line, col, w))
    }

    fn skip_line(&mut self) {
        self.cur.clear();
    }

    /// The next word, which must be `keyword` (case-insensitive).
    fn expect(&mut self, keyword: &str) -> Result<(), String> {
        match self.next() {
            Some((_, _, w)) if w.eq_ignore_ascii_case(keyword) => Ok(()),
            other => Err(self.unexpected(other, &format!("`{keyword}`"))),
        }
    }

    fn number(&mut self, what: &str) -> Result<Real, String> {
        let tok = self.next();
        let Some((l, c, w)) = tok else {
            return Err(self.unexpected(tok, what));
        };
        match w.parse::<Real>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err(format!("line {l}, column {c}: {what} `{w}` is not finite")),
            Err(_) => Err(self.unexpected(tok, what)),
        }
    }

    fn unexpected(&self, found: Option<(usize, usize, &str)>, expected: &str) -> String {
        match found {
            Some((l, c, w)) => format!("line {l}, column {c}: expected {expected}, found `{w}`"),
            None => format!(
                "line {}, column {}: expected {expected}, found end of file",
                self.end.0, self.end.1
            ),
        }
    }
}

fn read_ascii(text: &str) -> Result<Vec<[Vec3; 3]>, String> {
    let mut words = Words::new(text);
    let mut soup = Vec::new();
    words.expect("solid")?;
    words.skip_line(); // the solid's name
    loop {
        match words.next() {
            Some((_, _, w)) if w.eq_ignore_ascii_case("facet") => {
                words.expect("normal")?;
                for _ in 0..3 {
                    words.number("a normal component")?;
                }
                words.expect("outer")?;
                words.expect("loop")?;
                let mut tri = [Vec3::zeros(); 3];
                for p in &mut tri {
                    words.expect("vertex")?;
                    for k in 0..3 {
                        p[k] = words.number("a vertex coordinate")?;
                    }
                }
                words.expect("endloop")?;
                words.expect("endfacet")?;
                soup.push(tri);
            }
            Some((_, _, w)) if w.eq_ignore_ascii_case("endsolid") => {
                words.skip_line();
                // Several solids may follow each other in one file.
                match words.next() {
                    None => return Ok(soup),
                    Some((_, _, w)) if w.eq_ignore_ascii_case("solid") => words.skip_line(),
                    other => return Err(words.unexpected(other, "`solid` or end of file")),
                }
            }
            other => return Err(words.unexpected(other, "`facet` or `endsolid`")),
        }
    }
}

/// ASCII STL (`solid NAME ... endsolid NAME`), coordinates in shortest round-trip form.
pub fn write_stl_ascii(mesh: &Mesh, name: &str) -> String {
    let mut s = format!("solid {name}\n");
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let n = mesh.normal(t);
        let _ = writeln!(
            s,
            "  facet normal {:e} {:e} {:e}\n    outer loop",
            n.x, n.y, n.z
        );
        for &i in tri {
            let p = mesh.vertices[i as usize];
            let _ = writeln!(s, "      vertex {:e} {:e} {:e}", p.x, p.y, p.z);
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

/// Binary STL (coordinates rounded to f32). The header does not start with "solid".
pub fn write_stl_binary(mesh: &Mesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(84 + 50 * mesh.triangles.len());
    let mut header = [0u8; 80];
    let tag = b"binary STL written by demdeck";
    header[..tag.len()].copy_from_slice(tag);
    out.extend_from_slice(&header);
    out.extend_from_slice(&(mesh.triangles.len() as u32).to_le_bytes());
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let pts =
            std::iter::once(mesh.normal(t)).chain(tri.iter().map(|&i| mesh.vertices[i as usize]));
        for p in pts {
            for x in p.iter() {
                out.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    out
}

/// Topology of a mesh, for `demdeck check`.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshReport {
    pub triangles: usize,
    pub vertices: usize,
    pub bbox: Option<Aabb>,
    /// Edges used by one triangle only (the mesh is open there).
    pub open_edges: usize,
    /// Edges used by more than two triangles.
    pub nonmanifold_edges: usize,
    /// Edges shared by two triangles that traverse it in the same direction (one of the two
    /// is flipped).
    pub inconsistent_edges: usize,
    /// Zero-area triangles dropped when reading.
    pub degenerate_dropped: usize,
}

impl MeshReport {
    pub fn is_closed(&self) -> bool {
        self.open_edges == 0 && self.nonmanifold_edges == 0
    }

    /// One warning per problem, e.g. "mesh `drum` is open (24 boundary edges)".
    pub fn warnings(&self, name: &str) -> Vec<String> {
        let mut w = Vec::new();
        if self.open_edges > 0 {
            w.push(format!(
                "mesh `{name}` is open ({} boundary edges)",
                self.open_edges
            ));
        }
        if self.nonmanifold_edges > 0 {
            w.push(format!(
                "mesh `{name}` is non-manifold ({} edges shared by more than two triangles)",
                self.nonmanifold_edges
            ));
        }
        if self.inconsistent_edges > 0 {
            w.push(format!(
                "mesh `{name}` is inconsistently oriented ({} edges traversed in the same \
                 direction by both their triangles)",
                self.inconsistent_edges
            ));
        }
        if self.degenerate_dropped > 0 {
            w.push(format!(
                "mesh `{name}`: {} zero-area triangles dropped",
                self.degenerate_dropped
            ));
        }
        w
    }
}

/// Count open, non-manifold and inconsistently oriented edges.
pub fn check(mesh: &Mesh) -> MeshReport {
    // (low vertex, high vertex, traversed low -> high), sorted: equal edges are adjacent.
    let mut edges: Vec<(u32, u32, bool)> = mesh
        .triangles
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
        .map(|(a, b)| (a.min(b), a.max(b), a < b))
        .collect();
    edges.sort_unstable();
    let mut r = MeshReport {
        triangles: mesh.triangles.len(),
        vertices: mesh.vertices.len(),
        bbox: mesh.aabb(),
        open_edges: 0,
        nonmanifold_edges: 0,
        inconsistent_edges: 0,
        degenerate_dropped: mesh.degenerate_dropped,
    };
    for group in edges.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
        match group {
            [_] => r.open_edges += 1,
            [x, y] => r.inconsistent_edges += usize::from(x.2 == y.2),
            _ => r.nonmanifold_edges += 1,
        }
    }
    r
}

/// Two triangles `corner, corner + u, corner + u + v` and `corner, corner + u + v,
/// corner + v`; normal along `u x v`.
pub fn rectangle(corner: Vec3, u: Vec3, v: Vec3) -> Mesh {
    Mesh {
        vertices: vec![corner, corner + u, corner + u + v, corner + v],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        degenerate_dropped: 0,
    }
}

/// Closed axis-aligned box, 12 triangles, normals outward.
pub fn cuboid(lo: Vec3, hi: Vec3) -> Mesh {
    // Vertex i has corner bit k set when its coordinate k is `hi`.
    let vertices = (0..8)
        .map(|i| Vec3::from_fn(|k, _| if i >> k & 1 == 1 { hi[k] } else { lo[k] }))
        .collect();
    let mut triangles = Vec::with_capacity(12);
    for k in 0..3 {
        let (u, v) = (1 << ((k + 1) % 3), 1 << ((k + 2) % 3));
        for side in 0..2 {
            let base = side << k;
            // Counter-clockwise about +k; reversed on the low side.
            let q = [base, base | u, base | u | v, base | v];
            let q = if side == 1 {
                q
            } else {
                [q[0], q[3], q[2], q[1]]
            };
            triangles.push([q[0], q[1], q[2]]);
            triangles.push([q[0], q[2], q[3]]);
        }
    }
    Mesh {
        vertices,
        triangles,
        degenerate_dropped: 0,
    }
}

/// Lateral surface of a cylinder (no caps): axis from `point` along `dir` for `length`,
/// `segments` flat facets, normals outward. Facet vertices lie on the radius, so the
/// facets' mid-lines are at `radius cos(pi / segments)`.
pub fn cylinder_shell(point: Vec3, dir: Vec3, radius: Real, length: Real, segments: usize) -> Mesh {
    assert!(segments >= 3, "a cylinder needs at least 3 segments");
    let a = dir.normalize();
    let e1 = if a.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = (e1 - a * a.dot(&e1)).normalize();
    let e2 = a.cross(&e1);
    let n = segments as u32;
    let ring = (0..segments).map(|i| {
        let th = std::f64::consts::TAU * i as Real / segments as Real;
        point + radius * (th.cos() * e1 + th.sin() * e2)
    });
    let ring: Vec<Vec3> = ring.collect();
    let vertices = ring
        .iter()
        .copied()
        .chain(ring.iter().map(|&p| p + length * a))
        .collect();
    let triangles = (0..n)
        .flat_map(|i| {
            let j = (i + 1) % n;
            [[i, j, n + j], [i, n + j, n + i]]
        })
        .collect();
    Mesh {
        vertices,
        triangles,
        degenerate_dropped: 0,
    }
}

/// A square wire screen over the floor `x.0..x.1` by `y.0..y.1`, mid-plane `z = z0`.
///
/// Convention: wires of rectangular section `wire` (width) by `thickness` (height), so
/// every wire spans `z0 - thickness/2 ..= z0 + thickness/2` (top face at
/// `z0 + thickness/2`). Wires along y sit at `x = xc + (k + 1/2) pitch` with
/// `pitch = aperture + wire` and `xc` the middle of the floor (a square aperture is
/// centred on the floor's centre); wires along x likewise in y. Every wire runs over the
/// whole floor and is clipped to it (a wire cut by the floor's edge is narrower; slivers
/// under 1e-6 of the wire width are left out). Each wire is its own closed box: x- and
/// y-wires overlap at the crossings (the contact code merges coincident faces there). Over
/// a floor of whole pitches the open area fraction is `aperture^2 / pitch^2`.
pub fn screen(
    aperture: Real,
    wire: Real,
    thickness: Real,
    x: (Real, Real),
    y: (Real, Real),
    z0: Real,
) -> Mesh {
    assert!(aperture > 0.0 && wire > 0.0 && thickness > 0.0 && x.1 > x.0 && y.1 > y.0);
    let pitch = aperture + wire;
    let (zlo, zhi) = (z0 - 0.5 * thickness, z0 + 0.5 * thickness);
    // Clipped wire bands (lo, hi) across an interval.
    let bands = |(lo, hi): (Real, Real)| -> Vec<(Real, Real)> {
        let mid = 0.5 * (lo + hi);
        let kmax = ((hi - lo) / (2.0 * pitch)).ceil() as i64 + 1;
        (-kmax - 1..=kmax)
            .map(|k| mid + (k as Real + 0.5) * pitch)
            .map(|c| ((c - 0.5 * wire).max(lo), (c + 0.5 * wire).min(hi)))
            .filter(|(a, b)| b - a > 1e-6 * wire)
            .collect()
    };
    let mut mesh = Mesh::default();
    for (a, b) in bands(x) {
        mesh.append(&cuboid(Vec3::new(a, y.0, zlo), Vec3::new(b, y.1, zhi)));
    }
    for (a, b) in bands(y) {
        mesh.append(&cuboid(Vec3::new(x.0, a, zlo), Vec3::new(x.1, b, zhi)));
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    fn unit_cube() -> Mesh {
        cuboid(Vec3::zeros(), vec3(1.0, 1.0, 1.0))
    }

    fn soup(m: &Mesh) -> Vec<[Vec3; 3]> {
        m.triangles
            .iter()
            .map(|t| t.map(|i| m.vertices[i as usize]))
            .collect()
    }

    fn assert_clean(m: &Mesh, what: &str) {
        let r = check(m);
        println!("{what}: {r:?}");
        assert_eq!((r.triangles, r.vertices), (12, 8), "{what}");
        assert!(r.is_closed() && r.inconsistent_edges == 0, "{what}");
    }

    #[test]
    fn mesh_cube_generator_is_closed_and_outward() {
        let m = unit_cube();
        assert_clean(&m, "generated cube");
        let c = vec3(0.5, 0.5, 0.5);
        for t in 0..12 {
            let p = m.vertices[m.triangles[t][0] as usize];
            assert!(
                m.normal(t).dot(&(p - c)) > 0.0,
                "triangle {t} points inward"
            );
        }
    }

    #[test]
    fn mesh_stl_round_trips() {
        let cube = unit_cube().transformed(
            0.002,
            &axis_angle(vec3(1.0, 2.0, 3.0), 0.7),
            vec3(1.0, -2.0, 0.5),
        );
        let ascii = read_stl(write_stl_ascii(&cube, "cube").as_bytes(), "cube.stl").unwrap();
        assert_clean(&ascii, "ASCII round trip");
        let err = soup(&ascii)
            .iter()
            .flatten()
            .zip(soup(&cube).iter().flatten())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, Real::max);
        println!("ASCII round trip: max vertex error {err:e} (expected 0)");
        assert_eq!(soup(&ascii), soup(&cube));

        let mut bin = write_stl_binary(&cube);
        // A binary header may begin with "solid": detection goes by the size.
        bin[..12].copy_from_slice(b"solid cube  ");
        let b = read_stl(&bin, "cube.stl").unwrap();
        assert_clean(&b, "binary round trip");
        assert_eq!(soup(&b).len(), 12);
        let err = soup(&b)
            .iter()
            .flatten()
            .zip(soup(&cube).iter().flatten())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, Real::max);
        println!("binary round trip: max vertex error {err:e} (f32, expected < 1e-6)");
        assert!(err < 1e-6);
    }

    #[test]
    fn mesh_check_finds_open_and_flipped() {
        let mut m = unit_cube();
        m.triangles.pop();
        let r = check(&m);
        println!("one triangle removed: {r:?}; {:?}", r.warnings("cube"));
        assert_eq!((r.open_edges, r.inconsistent_edges), (3, 0));
        assert_eq!(
            r.warnings("cube"),
            ["mesh `cube` is open (3 boundary edges)"]
        );

        let mut m = unit_cube();
        m.triangles[4].swap(1, 2);
        let r = check(&m);
        println!("one triangle flipped: {r:?}");
        assert_eq!((r.open_edges, r.inconsistent_edges), (0, 3));
        assert!(r.warnings("cube")[0].contains("inconsistently oriented"));
    }

    #[test]
    fn mesh_transform_order_and_mirroring() {
        let m = rectangle(Vec3::zeros(), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0));
        let t = m.transformed(
            2.0,
            &axis_angle(Vec3::z(), std::f64::consts::FRAC_PI_2),
            vec3(10.0, 0.0, 0.0),
        );
        // (1, 0, 0) -> scale (2, 0, 0) -> rotate (0, 2, 0) -> translate (10, 2, 0)
        println!(
            "transformed vertex 1: {:?} (expected [10, 2, 0])",
            t.vertices[1]
        );
        assert!((t.vertices[1] - vec3(10.0, 2.0, 0.0)).norm() < 1e-12);
        let mirror = Mat3::from_diagonal(&vec3(1.0, 1.0, -1.0));
        let f = m.transformed(1.0, &mirror, Vec3::zeros());
        // The side the normal faced (+z) is mirrored to -z: the winding is reversed to follow.
        println!("mirrored normal: {:?} (expected [0, 0, -1])", f.normal(0));
        assert!((f.normal(0) - vec3(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn mesh_stl_errors_are_located() {
        let good = write_stl_ascii(&unit_cube(), "cube");
        let bad = good.replacen("vertex", "vertx", 1);
        let e = read_stl(bad.as_bytes(), "bad.stl").unwrap_err().to_string();
        println!("{e}");
        assert_eq!(
            e,
            "bad.stl: line 4, column 7: expected `vertex`, found `vertx`"
        );

        let cut = good.rsplit_once("endfacet").unwrap().0;
        let e = read_stl(cut.as_bytes(), "cut.stl").unwrap_err().to_string();
        println!("{e}");
        assert!(e.contains("expected `endfacet`, found end of file"), "{e}");

        let nan = good.replacen("vertex 0e0", "vertex NaN", 1);
        let e = read_stl(nan.as_bytes(), "nan.stl").unwrap_err().to_string();
        println!("{e}");
        assert!(e.contains("a vertex coordinate `NaN` is not finite"), "{e}");

        let mut bin = write_stl_binary(&unit_cube());
        bin[80..84].copy_from_slice(&1000u32.to_le_bytes());
        bin.resize(2000, 0);
        let e = read_stl(&bin, "t.stl").unwrap_err().to_string();
        println!("{e}");
        assert_eq!(
            e,
            "t.stl: truncated binary STL: header says 1000 triangles (50084 bytes), file has 2000 bytes"
        );

        for (bytes, want) in [
            (
                &b"solid empty\nendsolid empty\n"[..],
                "the STL holds no triangles",
            ),
            (&[0u8; 84][..], "the STL holds no triangles"),
            (&b""[..], "empty file"),
        ] {
            let e = read_stl(bytes, "e.stl").unwrap_err().to_string();
            println!("{e}");
            assert_eq!(e, format!("e.stl: {want}"));
        }
    }

    #[test]
    fn mesh_weld_and_degenerate() {
        let a = vec3(0.0, 0.0, 0.0);
        let b = vec3(1.0, 0.0, 0.0);
        let c = vec3(0.0, 1.0, 0.0);
        let near_b = b + vec3(1e-12, 0.0, 0.0);
        let m =
            Mesh::from_triangles(&[[a, b, c], [near_b, vec3(1.0, 1.0, 0.0), c], [a, b, 2.0 * b]]);
        println!(
            "welded: {} vertices, {} triangles, {} dropped",
            m.vertices.len(),
            m.triangles.len(),
            m.degenerate_dropped
        );
        assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
        assert_eq!(m.degenerate_dropped, 1);
    }

    #[test]
    fn mesh_cylinder_shell_is_an_open_tube() {
        let m = cylinder_shell(Vec3::zeros(), Vec3::z(), 0.1, 0.3, 24);
        let r = check(&m);
        println!("cylinder shell: {r:?}");
        assert_eq!(
            (r.triangles, r.open_edges, r.inconsistent_edges),
            (48, 48, 0)
        );
        assert_eq!(
            r.warnings("drum")[0],
            "mesh `drum` is open (48 boundary edges)"
        );
        let p = m.vertices[m.triangles[0][0] as usize];
        assert!(m.normal(0).dot(&vec3(p.x, p.y, 0.0)) > 0.0);
    }

    /// Area of the union of the screen's upward faces (exact for axis-aligned rectangles).
    fn covered_area(m: &Mesh) -> Real {
        let rects: Vec<[Real; 4]> = (0..m.triangles.len())
            .filter(|&t| m.normal(t).z > 0.5)
            .map(|t| {
                let p = m.triangles[t].map(|i| m.vertices[i as usize]);
                let f =
                    |k: usize, g: fn(Real, Real) -> Real| p.iter().map(|v| v[k]).reduce(g).unwrap();
                [
                    f(0, Real::min),
                    f(0, Real::max),
                    f(1, Real::min),
                    f(1, Real::max),
                ]
            })
            .collect();
        let mut xs: Vec<Real> = rects.iter().flat_map(|r| [r[0], r[1]]).collect();
        let mut ys: Vec<Real> = rects.iter().flat_map(|r| [r[2], r[3]]).collect();
        for v in [&mut xs, &mut ys] {
            v.sort_by(Real::total_cmp);
            v.dedup();
        }
        let mut area = 0.0;
        for i in 0..xs.len() - 1 {
            for j in 0..ys.len() - 1 {
                let (x, y) = (0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1]));
                if rects
                    .iter()
                    .any(|r| r[0] < x && x < r[1] && r[2] < y && y < r[3])
                {
                    area += (xs[i + 1] - xs[i]) * (ys[j + 1] - ys[j]);
                }
            }
        }
        area
    }

    #[test]
    fn mesh_screen_open_area() {
        let (a, w) = (4.0e-3, 1.5e-3);
        let p = a + w;
        for n in [10, 7] {
            let side = n as Real * p;
            let m = screen(a, w, w, (0.0, side), (-0.5 * side, 0.5 * side), 0.01);
            let r = check(&m);
            assert!(r.is_closed() && r.inconsistent_edges == 0);
            let open = 1.0 - covered_area(&m) / (side * side);
            let want = a * a / (p * p);
            println!(
                "screen {n} x {n} pitches: {} triangles, open fraction {open:.12} (expected {want:.12})",
                r.triangles
            );
            assert!((open - want).abs() < 1e-9);
            let top = m.vertices.iter().map(|v| v.z).fold(Real::MIN, Real::max);
            assert!((top - (0.01 + 0.5 * w)).abs() < 1e-15);
        }
        for a in [8.0e-3, 5.8e-3, 4.0e-3] {
            let m = screen(a, 1.5e-3, 1.5e-3, (0.0, 0.185), (0.0, 0.185), 0.0);
            let open = 1.0 - covered_area(&m) / (0.185 * 0.185);
            println!(
                "study screen, aperture {a}: {} triangles, open fraction {open:.4} (periodic {:.4})",
                m.triangles.len(),
                a * a / ((a + 1.5e-3) * (a + 1.5e-3))
            );
        }
    }
}
