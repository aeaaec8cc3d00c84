//! Sphere contacts with triangle-mesh walls: a uniform grid over the triangles, the closest
//! point on a triangle, and the dedup that yields one contact per touching region.
//!
//! # One contact per touching region
//! Every triangle near the sphere reports its closest feature (face, edge or vertex) when
//! closer than the radius. Then:
//! 1. Local-minimum test: an edge point is kept only if no triangle on that edge slopes
//!    towards the centre (then that triangle has a closer point of its own), a vertex only
//!    if no edge from it does. This drops, e.g., the diagonal of a flat square the sphere
//!    rests beside, or a cube corner reported by a face whose closest point is the corner
//!    while the sphere touches the edge next to it.
//! 2. The survivors are sorted (faces first, then by feature key, then triangle id) and
//!    merged: a contact is dropped if an earlier one has the same key (an edge found by both
//!    its triangles, a vertex by its whole fan), if an earlier face contact's plane holds its
//!    point (the point is then inside the disc where the sphere cuts that plane: the same
//!    flat contact region; this merges the diagonal of a square the sphere sits exactly
//!    over, and the coincident faces and buried edges where a screen's x- and y-wire boxes
//!    overlap), or if it is at an earlier contact's point.
//!
//! # Keys for tangential history
//! [`MeshContact::key`] names the touching feature: an edge by its sorted vertex pair, a
//! vertex by its id, and a face by its *planar patch* (the connected set of coplanar
//! triangles it belongs to). Edges and vertices inside a patch take the patch's key, so a
//! sphere rolling across the diagonals of a flat floor keeps one key. Where a contact moves
//! between non-coplanar triangles (a faceted drum) or onto a boundary edge the key changes:
//! see [`MeshContact::key`] for what the integrator should do.

use crate::math::{Real, Vec3};
use crate::scene::clump::Mat3;
use crate::scene::stl::Mesh;

/// What part of a triangle is closest to the sphere centre. Vertex ids index
/// [`Mesh::vertices`]; an edge's ids are sorted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Feature {
    Face,
    Edge(u32, u32),
    Vertex(u32),
}

/// One sphere-mesh contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshContact {
    /// The lowest-numbered reporting triangle.
    pub triangle: u32,
    pub feature: Feature,
    /// Stable identity of the touching feature, for tangential history per (particle,
    /// mesh, key): a planar patch (face, or an edge or vertex inside a flat region), an edge
    /// or a vertex. Unique among the contacts of one query. When a key disappears and a new
    /// one appears in the same step for the same particle and mesh (the contact moved to a
    /// non-coplanar neighbour or onto an edge), the integrator should hand the old history
    /// to the new contact whose normal is closest to the old one (if within ~30 degrees),
    /// projected onto the new tangent plane, rather than restart from zero.
    pub key: u64,
    /// Closest point on the mesh.
    pub point: Vec3,
    /// Unit vector from `point` towards the sphere centre.
    pub normal: Vec3,
    /// Radius minus distance, > 0.
    pub overlap: Real,
}

/// Key tags (top two bits): patch, edge, vertex.
const TAG_EDGE: u64 = 1 << 62;
const TAG_VERTEX: u64 = 2 << 62;
/// Relative slope under which an edge or vertex still counts as a local minimum.
const SLOPE_TOL: Real = 1e-9;
/// Normals closer than this (1 - cos) are parallel for coplanarity of neighbours.
const COPLANAR_TOL: Real = 1e-10;

/// A triangle prepared for queries.
#[derive(Clone, Debug)]
struct Tri {
    v: [Vec3; 3],
    /// Unit normal from the winding.
    n: Vec3,
    /// In-plane unit normal of edge k (from `v[k]` to `v[k+1]`), pointing into the triangle.
    m: [Vec3; 3],
    ids: [u32; 3],
    /// Index into the edge tables for edge k.
    edges: [u32; 3],
    /// Key of the planar patch.
    patch: u64,
    /// Cell range of the bounding box (inclusive).
    lo: [u32; 3],
    hi: [u32; 3],
}

/// A mesh binned on a uniform dense grid over its bounding box, with the adjacency the
/// dedup needs. The grid holds its own copy of the geometry, in the pose it was built in.
///
/// Moving meshes: a rigidly moving mesh is built once in its body frame and queried with
/// [`MeshGrid::contacts_posed`]; a deforming mesh is rebuilt (cost O(triangles)).
#[derive(Clone, Debug)]
pub struct MeshGrid {
    tris: Vec<Tri>,
    vertices: Vec<Vec3>,
    /// Triangles on edge e: `edge_tris[edge_start[e]..edge_start[e + 1]]`, as `3 t + k`.
    edge_start: Vec<u32>,
    edge_tris: Vec<u32>,
    edge_key: Vec<u64>,
    /// Neighbours of vertex v: `nb[nb_start[v]..nb_start[v + 1]]`.
    nb_start: Vec<u32>,
    nb: Vec<u32>,
    vertex_key: Vec<u64>,
    origin: Vec3,
    inv_cell: Real,
    dims: [u32; 3],
    /// Triangles of cell c: `cell_tris[cell_start[c]..cell_start[c + 1]]`.
    cell_start: Vec<u32>,
    cell_tris: Vec<u32>,
    /// Length tolerance for coincident points (1e-9 of the mesh's size and position).
    tol: Real,
}

impl MeshGrid {
    /// Bin `mesh` with cells of about `cell` (use at least the largest particle diameter
    /// plus the skin). The cell grows when the dense grid would have more than
    /// max(4096, 8 x triangles) cells, so memory stays O(triangles). Zero-area triangles
    /// are never touched.
    pub fn new(mesh: &Mesh, cell: Real) -> MeshGrid {
        assert!(
            mesh.vertices.len() < 1 << 31,
            "too many vertices for the key encoding"
        );
        let nv = mesh.vertices.len();
        let mut tris: Vec<Tri> = mesh
            .triangles
            .iter()
            .map(|&ids| {
                let v = ids.map(|i| mesh.vertices[i as usize]);
                let n = (v[1] - v[0])
                    .cross(&(v[2] - v[0]))
                    .try_normalize(0.0)
                    .unwrap_or_default();
                let m = std::array::from_fn(|k| {
                    n.cross(&(v[(k + 1) % 3] - v[k]))
                        .try_normalize(0.0)
                        .unwrap_or_default()
                });
                Tri {
                    v,
                    n,
                    m,
                    ids,
                    edges: [0; 3],
                    patch: 0,
                    lo: [0; 3],
                    hi: [0; 3],
                }
            })
            .collect();

        // Edges: (low vertex, high vertex, 3 t + k), sorted so equal edges are adjacent.
        let mut slots: Vec<(u32, u32, u32)> = (0..tris.len() as u32)
            .flat_map(|t| (0..3).map(move |k| (t, k)))
            .map(|(t, k)| {
                let ids = tris[t as usize].ids;
                let (a, b) = (ids[k as usize], ids[(k as usize + 1) % 3]);
                (a.min(b), a.max(b), 3 * t + k)
            })
            .collect();
        slots.sort_unstable();
        let mut edge_start = vec![0u32];
        let mut edge_tris = Vec::with_capacity(slots.len());
        let mut edge_ab = Vec::new();
        for group in slots.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
            let e = edge_ab.len() as u32;
            edge_ab.push((group[0].0, group[0].1));
            for &(_, _, s) in group {
                tris[s as usize / 3].edges[s as usize % 3] = e;
                edge_tris.push(s);
            }
            edge_start.push(edge_tris.len() as u32);
        }
        let ne = edge_ab.len();
        let edge_of = |e: usize| &edge_tris[edge_start[e] as usize..edge_start[e + 1] as usize];

        // Planar patches: union-find over edges shared by exactly two parallel triangles.
        let mut parent: Vec<u32> = (0..tris.len() as u32).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                parent[i as usize] = parent[parent[i as usize] as usize];
                i = parent[i as usize];
            }
            i
        }
        let flat: Vec<bool> = (0..ne)
            .map(|e| match *edge_of(e) {
                [s0, s1] => {
                    let (n0, n1) = (tris[s0 as usize / 3].n, tris[s1 as usize / 3].n);
                    n0 != Vec3::zeros() && n0.dot(&n1) >= 1.0 - COPLANAR_TOL
                }
                _ => false,
            })
            .collect();
        for e in (0..ne).filter(|&e| flat[e]) {
            let s = edge_of(e);
            let (r0, r1) = (root(&mut parent, s[0] / 3), root(&mut parent, s[1] / 3));
            // The smaller root wins: a patch is named by its lowest triangle id.
            parent[r0.max(r1) as usize] = r0.min(r1);
        }
        for (t, tri) in tris.iter_mut().enumerate() {
            tri.patch = root(&mut parent, t as u32) as u64;
        }
        let edge_key: Vec<u64> = (0..ne)
            .map(|e| {
                if flat[e] {
                    tris[edge_of(e)[0] as usize / 3].patch
                } else {
                    TAG_EDGE | (edge_ab[e].0 as u64) << 31 | edge_ab[e].1 as u64
                }
            })
            .collect();

        // Vertex neighbours, and whether all a vertex's edges lie inside one patch.
        let mut nb_count = vec![0u32; nv + 1];
        for &(a, b) in &edge_ab {
            nb_count[a as usize + 1] += 1;
            nb_count[b as usize + 1] += 1;
        }
        let mut nb_start = nb_count;
        for v in 0..nv {
            nb_start[v + 1] += nb_start[v];
        }
        let mut fill = nb_start.clone();
        let mut nb = vec![0u32; nb_start[nv] as usize];
        let mut vertex_key: Vec<u64> = (0..nv as u64).map(|v| TAG_VERTEX | v).collect();
        // None: no edge yet; Some(key) while every edge so far is inside patch `key`.
        let mut inner: Vec<Option<Option<u64>>> = vec![None; nv];
        for (e, &(a, b)) in edge_ab.iter().enumerate() {
            for (p, q) in [(a, b), (b, a)] {
                nb[fill[p as usize] as usize] = q;
                fill[p as usize] += 1;
                let k = flat[e].then_some(edge_key[e]);
                let slot = &mut inner[p as usize];
                *slot = Some(match *slot {
                    None => k,
                    Some(prev) if prev == k => prev,
                    Some(_) => None,
                });
            }
        }
        for (v, k) in inner.iter().enumerate() {
            if let Some(Some(k)) = k {
                vertex_key[v] = *k;
            }
        }

        // Dense grid over the bounding box of the non-degenerate triangles.
        let (lo, hi) = tris
            .iter()
            .filter(|t| t.n != Vec3::zeros())
            .flat_map(|t| t.v)
            .fold(
                (Vec3::repeat(Real::MAX), Vec3::repeat(Real::MIN)),
                |(lo, hi), p| (lo.inf(&p), hi.sup(&p)),
            );
        let (lo, hi) = if lo.x <= hi.x {
            (lo, hi)
        } else {
            (Vec3::zeros(), Vec3::zeros())
        };
        let extent = hi - lo;
        let tol = 1e-9 * (extent.norm() + lo.abs().max().max(hi.abs().max()));
        let max_cells = (8 * tris.len()).max(4096) as Real;
        let mut cell = cell.max(1e-3 * extent.max()).max(Real::MIN_POSITIVE);
        let dims_for = |c: Real| extent.map(|e| (e / c).floor() + 1.0);
        while dims_for(cell).product() > max_cells {
            cell *= 1.25;
        }
        let d = dims_for(cell);
        let dims = [d.x as u32, d.y as u32, d.z as u32];
        let inv_cell = 1.0 / cell;
        let cell_of = |p: Vec3| -> [u32; 3] {
            std::array::from_fn(|k| {
                (((p[k] - lo[k]) * inv_cell).floor().max(0.0) as u32).min(dims[k] - 1)
            })
        };
        let ncells = dims.iter().map(|&d| d as usize).product::<usize>();
        let mut cell_start = vec![0u32; ncells + 1];
        let index = |i: [u32; 3]| ((i[2] * dims[1] + i[1]) * dims[0] + i[0]) as usize;
        for t in tris.iter_mut().filter(|t| t.n != Vec3::zeros()) {
            let tlo = t.v[0].inf(&t.v[1]).inf(&t.v[2]);
            let thi = t.v[0].sup(&t.v[1]).sup(&t.v[2]);
            (t.lo, t.hi) = (cell_of(tlo), cell_of(thi));
        }
        let each_cell = |t: &Tri, f: &mut dyn FnMut(usize)| {
            for z in t.lo[2]..=t.hi[2] {
                for y in t.lo[1]..=t.hi[1] {
                    for x in t.lo[0]..=t.hi[0] {
                        f(index([x, y, z]));
                    }
                }
            }
        };
        for t in tris.iter().filter(|t| t.n != Vec3::zeros()) {
            each_cell(t, &mut |c| cell_start[c + 1] += 1);
        }
        for c in 0..ncells {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut cell_tris = vec![0u32; cell_start[ncells] as usize];
        for (i, t) in tris
            .iter()
            .enumerate()
            .filter(|(_, t)| t.n != Vec3::zeros())
        {
            each_cell(t, &mut |c| {
                cell_tris[fill[c] as usize] = i as u32;
                fill[c] += 1;
            });
        }

        MeshGrid {
            tris,
            vertices: mesh.vertices.clone(),
            edge_start,
            edge_tris,
            edge_key,
            nb_start,
            nb,
            vertex_key,
            origin: lo,
            inv_cell,
            dims,
            cell_start,
            cell_tris,
            tol,
        }
    }

    /// Contacts of the sphere (`centre`, `radius`) with the mesh in the pose it was built
    /// in, one per touching region, sorted (faces first, then by key). Replaces the
    /// contents of `out` (reuse it: no allocation once it has grown).
    pub fn contacts(&self, centre: Vec3, radius: Real, out: &mut Vec<MeshContact>) {
        out.clear();
        let q = |p: Vec3| (p - self.origin).map(|x| (x * self.inv_cell).floor());
        let (qlo, qhi) = (
            q(centre - Vec3::repeat(radius)),
            q(centre + Vec3::repeat(radius)),
        );
        let max = Vec3::from_fn(|k, _| (self.dims[k] - 1) as Real);
        // Also rejects NaN centres.
        if !(0..3).all(|k| qhi[k] >= 0.0 && qlo[k] <= max[k]) {
            return;
        }
        let qlo: [u32; 3] = std::array::from_fn(|k| qlo[k].max(0.0) as u32);
        let qhi: [u32; 3] = std::array::from_fn(|k| qhi[k].min(max[k]) as u32);
        for z in qlo[2]..=qhi[2] {
            for y in qlo[1]..=qhi[1] {
                for x in qlo[0]..=qhi[0] {
                    let c = ((z * self.dims[1] + y) * self.dims[0] + x) as usize;
                    let range = self.cell_start[c] as usize..self.cell_start[c + 1] as usize;
                    for &t in &self.cell_tris[range] {
                        let tri = &self.tris[t as usize];
                        // A triangle in several visited cells is handled in the first one
                        // (the low corner of its range within the query's): no scratch set.
                        let first = [x, y, z] == std::array::from_fn(|k| tri.lo[k].max(qlo[k]));
                        if first {
                            self.touch(t, centre, radius, out);
                        }
                    }
                }
            }
        }
        self.merge(out);
    }

    /// [`contacts`](Self::contacts) for a mesh moved rigidly from its build pose to
    /// `x_world = rotation x_body + translation` (`rotation` orthonormal). Points and
    /// normals come back in world coordinates.
    pub fn contacts_posed(
        &self,
        rotation: &Mat3,
        translation: Vec3,
        centre: Vec3,
        radius: Real,
        out: &mut Vec<MeshContact>,
    ) {
        self.contacts(rotation.tr_mul(&(centre - translation)), radius, out);
        for c in out.iter_mut() {
            c.point = rotation * c.point + translation;
            c.normal = rotation * c.normal;
        }
    }

    /// Triangle `t`'s contact, if its closest point is within `radius` and a local minimum
    /// of the distance over the mesh.
    #[inline]
    fn touch(&self, t: u32, centre: Vec3, radius: Real, out: &mut Vec<MeshContact>) {
        let tri = &self.tris[t as usize];
        let (point, region) = closest_on_triangle(centre, &tri.v, tri.n);
        let d2 = (centre - point).norm_squared();
        if d2 >= radius * radius {
            return;
        }
        let d = d2.sqrt();
        let dir = centre - point;
        let (feature, key) = match region {
            Region::Face => (Feature::Face, tri.patch),
            Region::Edge(k) => {
                let e = tri.edges[k] as usize;
                let slots =
                    &self.edge_tris[self.edge_start[e] as usize..self.edge_start[e + 1] as usize];
                let slopes_down = slots.iter().any(|&s| {
                    self.tris[s as usize / 3].m[s as usize % 3].dot(&dir) > SLOPE_TOL * d
                });
                if slopes_down {
                    return;
                }
                let (a, b) = (tri.ids[k], tri.ids[(k + 1) % 3]);
                (Feature::Edge(a.min(b), a.max(b)), self.edge_key[e])
            }
            Region::Vertex(k) => {
                let v = tri.ids[k] as usize;
                let p = self.vertices[v];
                let nbs = &self.nb[self.nb_start[v] as usize..self.nb_start[v + 1] as usize];
                let slopes_down = nbs.iter().any(|&w| {
                    let e = self.vertices[w as usize] - p;
                    e.dot(&dir) > SLOPE_TOL * d * e.norm()
                });
                if slopes_down {
                    return;
                }
                (Feature::Vertex(v as u32), self.vertex_key[v])
            }
        };
        // A centre exactly on the surface has no direction: take the winding's side.
        let normal = if d > 0.0 { dir / d } else { tri.n };
        out.push(MeshContact {
            triangle: t,
            feature,
            key,
            point,
            normal,
            overlap: radius - d,
        });
    }

    /// Sort and drop duplicates of one touching region (see the module docs).
    fn merge(&self, out: &mut Vec<MeshContact>) {
        let rank = |c: &MeshContact| (!matches!(c.feature, Feature::Face), c.key, c.triangle);
        out.sort_unstable_by_key(rank);
        let mut kept = 0;
        for i in 0..out.len() {
            let c = out[i];
            let dup = out[..kept].iter().any(|k| {
                k.key == c.key
                    || (k.feature == Feature::Face
                        && (c.point - k.point).dot(&k.normal).abs() <= self.tol)
                    || (c.point - k.point).norm() <= self.tol
            });
            if !dup {
                out[kept] = c;
                kept += 1;
            }
        }
        out.truncate(kept);
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }
}

/// Closest-point region of a triangle: its interior, edge k (`v[k]` to `v[k+1]`), vertex k.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Region {
    Face,
    Edge(usize),
    Vertex(usize),
}

/// Closest point to `p` on triangle `v` (unit normal `n`), after Ericson, Real-Time
/// Collision Detection, 5.1.5: the Voronoi regions by signs of dot products, no division
/// until the region is known. Interior points are projected along `n`, exact for a plane.
#[inline]
fn closest_on_triangle(p: Vec3, v: &[Vec3; 3], n: Vec3) -> (Vec3, Region) {
    let [a, b, c] = *v;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Region::Vertex(0));
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Region::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), Region::Edge(0));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Region::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), Region::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Region::Edge(1));
    }
    (p - n * ap.dot(&n), Region::Face)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::scene::stl::{cuboid, rectangle, screen};

    impl MeshGrid {
        /// The same pipeline over every triangle.
        fn contacts_brute(&self, centre: Vec3, radius: Real, out: &mut Vec<MeshContact>) {
            out.clear();
            for t in 0..self.tris.len() as u32 {
                if self.tris[t as usize].n != Vec3::zeros() {
                    self.touch(t, centre, radius, out);
                }
            }
            self.merge(out);
        }
    }

    fn query(mesh: &Mesh, centre: Vec3, radius: Real) -> Vec<MeshContact> {
        let grid = MeshGrid::new(mesh, 2.0 * radius);
        let mut out = Vec::new();
        grid.contacts(centre, radius, &mut out);
        for c in &out {
            println!(
                "  tri {} {:?} key {:#x} point {:.6?} normal {:.6?} overlap {:e}",
                c.triangle, c.feature, c.key, c.point, c.normal, c.overlap
            );
        }
        out
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).norm() < 1e-12
    }

    fn square() -> Mesh {
        rectangle(Vec3::zeros(), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0))
    }

    #[test]
    fn mesh_sphere_over_shared_diagonal_is_one_face_contact() {
        let (r, h) = (0.1, 0.09);
        for (x, y) in [
            (0.5, 0.5),
            (0.3, 0.3),
            (0.5 + 1e-16, 0.5),
            (0.4, 0.4 + 1e-13),
        ] {
            let out = query(&square(), vec3(x, y, h), r);
            println!(
                "over diagonal at ({x}, {y}): {} contacts (expected 1), overlap {:e} (expected {:e})",
                out.len(),
                out[0].overlap,
                r - h
            );
            assert_eq!(out.len(), 1);
            assert!(close(out[0].normal, Vec3::z()));
            assert_eq!(out[0].overlap, r - h);
            assert_eq!(out[0].key, 0, "the square's patch");
        }
    }

    #[test]
    fn mesh_sphere_over_fan_vertex_is_one_contact() {
        let n = 6;
        let mut vertices = vec![Vec3::zeros()];
        vertices.extend((0..n).map(|i| {
            let th = std::f64::consts::TAU * i as Real / n as Real;
            vec3(th.cos(), th.sin(), 0.0)
        }));
        let triangles = (0..n as u32)
            .map(|i| [0, 1 + i, 1 + (i + 1) % n as u32])
            .collect();
        let fan = Mesh {
            vertices,
            triangles,
            degenerate_dropped: 0,
        };
        let out = query(&fan, vec3(0.0, 0.0, 0.05), 0.1);
        println!("over the fan's centre: {} contacts (expected 1)", out.len());
        assert_eq!(out.len(), 1);
        assert!(close(out[0].normal, Vec3::z()) && (out[0].overlap - 0.05).abs() < 1e-15);
        // The centre vertex is inside the flat fan: its key is the patch's.
        assert_eq!(out[0].key, 0);
    }

    #[test]
    fn mesh_sphere_beyond_outer_edge_is_one_edge_contact() {
        let r = 0.1;
        let c = vec3(1.05, 0.5, 0.06);
        let out = query(&square(), c, r);
        let want = vec3(0.05, 0.0, 0.06).normalize();
        println!(
            "beyond the edge x = 1: {} contacts (expected 1), normal {:?} (expected {want:?})",
            out.len(),
            out[0].normal
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].feature, Feature::Edge(1, 2));
        assert!(close(out[0].normal, want) && close(out[0].point, vec3(1.0, 0.5, 0.0)));
        assert!((out[0].overlap - (r - (0.05f64.hypot(0.06)))).abs() < 1e-15);
    }

    #[test]
    fn mesh_sphere_in_concave_corner_touches_two_faces() {
        let cube = cuboid(Vec3::zeros(), vec3(1.0, 1.0, 1.0));
        let (r, g) = (0.1, 0.095);
        for x in [0.5, 0.2, 0.11] {
            let out = query(&cube, vec3(x, g, g), r);
            println!(
                "inside, on floor and wall y = 0 at x = {x}: {} contacts (expected 2 faces)",
                out.len()
            );
            assert_eq!(out.len(), 2);
            assert!(
                out.iter()
                    .all(|c| c.feature == Feature::Face && (c.overlap - (r - g)).abs() < 1e-15)
            );
            let mut ns: Vec<Vec3> = out.iter().map(|c| c.normal).collect();
            ns.sort_by(|a, b| a.y.total_cmp(&b.y));
            assert!(close(ns[0], Vec3::z()) && close(ns[1], Vec3::y()));
        }
        let out = query(&cube, vec3(g, g, g), r);
        println!(
            "inside the corner: {} contacts (expected 3 faces)",
            out.len()
        );
        assert_eq!(out.len(), 3);
    }

    #[test]
    fn mesh_sphere_on_convex_edge_and_corner() {
        let cube = cuboid(Vec3::zeros(), vec3(1.0, 1.0, 1.0));
        let r = 0.1;
        let s = 0.09 / 2f64.sqrt();
        for y in [0.5, 0.03] {
            let out = query(&cube, vec3(1.0 + s, y, 1.0 + s), r);
            let want = vec3(1.0, 0.0, 1.0).normalize();
            println!(
                "outside on edge x = z = 1 at y = {y}: {} contacts (expected 1 edge), normal {:?} (expected {want:?})",
                out.len(),
                out[0].normal
            );
            assert_eq!(out.len(), 1);
            assert!(matches!(out[0].feature, Feature::Edge(..)));
            assert!(close(out[0].normal, want) && (out[0].overlap - 0.01).abs() < 1e-15);
        }
        let t = 0.09 / 3f64.sqrt();
        let out = query(&cube, vec3(1.0 + t, 1.0 + t, 1.0 + t), r);
        println!(
            "outside on the corner: {} contacts (expected 1 vertex)",
            out.len()
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].feature, Feature::Vertex(7));
        assert!(close(out[0].normal, vec3(1.0, 1.0, 1.0).normalize()));
    }

    #[test]
    fn mesh_screen_contacts_are_not_duplicated() {
        let (a, w) = (4.0e-3, 1.5e-3);
        let p = a + w;
        let m = screen(a, w, w, (-5.0 * p, 5.0 * p), (-5.0 * p, 5.0 * p), 0.0);
        let r = 0.75 * a;
        let top = 0.5 * w;
        // Wires are centred at +-p/2: (p/2, p/2) is a crossing.
        let cross = 0.5 * p;
        for (dx, dy) in [
            (0.0, 0.0),
            (0.3 * w, 0.0),
            (0.45 * w, 0.2 * w),
            (0.5 * w, 0.5 * w),
            (0.6 * w, 0.1 * w),
        ] {
            let out = query(&m, vec3(cross + dx, cross + dy, top + 0.9 * r), r);
            println!(
                "on a crossing, offset ({dx:.5}, {dy:.5}): {} contacts (expected 1)",
                out.len()
            );
            assert_eq!(out.len(), 1);
            assert!(close(out[0].normal, Vec3::z()) && (out[0].overlap - 0.1 * r).abs() < 1e-15);
        }
        // Centred over an aperture it rests on the four wires' inner top edges.
        let h = (r * r - 0.25 * a * a).sqrt();
        let out = query(&m, vec3(0.0, 0.0, top + 0.99 * h), r);
        println!(
            "diameter 1.5 aperture in an aperture: {} contacts (expected 4 edges)",
            out.len()
        );
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|c| matches!(c.feature, Feature::Edge(..))));
        // Smaller than the aperture, centred in it at the wires' height: nothing.
        let out = query(&m, vec3(0.0, 0.0, 0.0), 0.49 * a);
        println!(
            "diameter 0.98 aperture in an aperture: {} contacts (expected 0)",
            out.len()
        );
        assert!(out.is_empty());
    }

    #[test]
    fn mesh_posed_query_matches_moved_mesh() {
        let cube = cuboid(Vec3::zeros(), vec3(1.0, 1.0, 1.0));
        let rot = crate::scene::stl::axis_angle(vec3(0.3, -1.0, 0.5), 1.1);
        let t = vec3(2.0, -1.0, 0.5);
        let grid = MeshGrid::new(&cube, 0.2);
        let moved = MeshGrid::new(&cube.transformed(1.0, &rot, t), 0.2);
        let c = rot * vec3(1.05, 0.5, 0.5) + t;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        grid.contacts_posed(&rot, t, c, 0.1, &mut a);
        moved.contacts(c, 0.1, &mut b);
        println!("posed {a:?}\nmoved {b:?}");
        assert_eq!(a.len(), 1);
        assert!(close(a[0].point, b[0].point) && close(a[0].normal, b[0].normal));
        assert!((a[0].overlap - b[0].overlap).abs() < 1e-12);
    }

    #[test]
    fn mesh_grid_matches_brute_force() {
        // A 71 x 71 height field: 10 082 triangles.
        let n = 71;
        let height = |x: Real, y: Real| 0.05 * (6.0 * x).sin() * (5.0 * y).cos();
        let mut vertices = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (i as Real / n as Real, j as Real / n as Real);
                vertices.push(vec3(x, y, height(x, y)));
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let triangles = (0..n)
            .flat_map(|j| {
                (0..n).flat_map(move |i| {
                    [
                        [id(i, j), id(i + 1, j), id(i + 1, j + 1)],
                        [id(i, j), id(i + 1, j + 1), id(i, j + 1)],
                    ]
                })
            })
            .collect();
        let mesh = Mesh {
            vertices,
            triangles,
            degenerate_dropped: 0,
        };
        let grid = MeshGrid::new(&mesh, 0.06);
        let mut seed = 0x9e3779b97f4a7c15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as Real / (1u64 << 53) as Real
        };
        let spheres: Vec<(Vec3, Real)> = (0..1000)
            .map(|_| {
                let (x, y, r) = (rnd() * 1.2 - 0.1, rnd() * 1.2 - 0.1, 0.005 + 0.025 * rnd());
                (vec3(x, y, height(x, y) + r * (2.0 * rnd() - 0.8)), r)
            })
            .collect();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let (mut found, mut multi) = (0, 0);
        for &(c, r) in &spheres {
            grid.contacts(c, r, &mut a);
            grid.contacts_brute(c, r, &mut b);
            assert_eq!(a, b, "sphere at {c:?} radius {r}");
            found += a.len();
            multi += usize::from(a.len() > 1);
        }
        let t0 = std::time::Instant::now();
        for &(c, r) in &spheres {
            grid.contacts(c, r, &mut a);
        }
        let t_grid = t0.elapsed();
        let t0 = std::time::Instant::now();
        for &(c, r) in &spheres {
            grid.contacts_brute(c, r, &mut b);
        }
        let t_brute = t0.elapsed();
        println!(
            "{} triangles, 1000 spheres: {found} contacts ({multi} spheres with several), grid {t_grid:?}, brute force {t_brute:?}",
            grid.len()
        );
        assert!(found > 300);
    }
}
