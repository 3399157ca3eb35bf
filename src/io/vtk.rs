//! ParaView output (MercuryDPM's VTK files, `shared/reference/mercurydpm-conventions.md` §1.5):
//!
//! * `<name>Particle_<k>.vtu` ([`write_particles`]): a VTK XML UnstructuredGrid with one
//!   `VTK_VERTEX` cell per particle, in id order. Points are the particle positions; point data
//!   `Velocity` and `AngularVelocity` (3 components), `Radius`, `speciesType` and `Id` (Int32).
//! * `<name>Wall_<k>.vtu` ([`write_walls`]): the wall surfaces as `VTK_POLYGON` cells, clipped to
//!   the domain box ([`display_box`]), with point data `wallId` (the wall's index). The geometry
//!   comes from [`wall_polygons`].
//! * `<name>.pvd` and `<name>Wall.pvd` ([`pvd`]): ParaView collections of the two series.
//! * `<name>.py` ([`paraview_script`]): a loader for `paraview --script=<name>.py` and `pvpython`.
//!
//! Both `.vtu` files carry the time twice: in the comment `<!-- time t-->` that MercuryDPM writes,
//! and as FieldData `TIME` (with the step number as `CYCLE`), which ParaView and VisIt read.
//!
//! The XML is written by hand, in ASCII like MercuryDPM's: vtkio can write neither comments nor
//! FieldData, and the writer is short. Floating-point values are Float64 and printed as the
//! shortest text that reads back to the same number, so a file holds the exact state. (Files of
//! every wall type were checked by hand to read with VTK 9.7.2's `vtkXMLUnstructuredGridReader`,
//! the reader ParaView uses: arrays, types, FieldData and polygon areas as written.)

use crate::error::{Error, Result};
use crate::math::{Vec3, format};
use crate::simulation::Simulation;
use crate::walls::axisymmetric::any_perpendicular;
use crate::walls::intersection::{clip, plane_in_box};
use crate::walls::{Axisymmetric, Wall, WallShape};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// Number of sectors a solid of revolution is drawn with.
pub const SECTORS: usize = 36;

/// VTK cell type numbers.
const VTK_VERTEX: u8 = 1;
const VTK_POLYGON: u8 = 7;

// ---------------------------------------------------------------------------------------------
// Particles
// ---------------------------------------------------------------------------------------------

/// Write the particles of `sim` to `path` as a `.vtu` file (see the module documentation).
pub fn write_particles(sim: &Simulation, path: &Path) -> Result<()> {
    std::fs::write(path, particles_vtu(sim)).map_err(|e| Error::io(path, e))
}

/// The text of the particle `.vtu` file.
pub fn particles_vtu(sim: &Simulation) -> String {
    let p = &sim.particles;
    let order: Vec<usize> = p.in_id_order().collect();
    let n = order.len();
    let mut out = String::with_capacity(200 * n + 2000);
    header(&mut out, sim);
    let _ = writeln!(out, "  <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");

    out.push_str("   <Points>\n");
    vec3_array(&mut out, "Position", order.iter().map(|&i| p.pos[i]));
    out.push_str("   </Points>\n");

    out.push_str("   <PointData Scalars=\"Radius\" Vectors=\"Velocity\">\n");
    vec3_array(&mut out, "Velocity", order.iter().map(|&i| p.vel[i]));
    vec3_array(&mut out, "AngularVelocity", order.iter().map(|&i| p.angular_velocity_of(i)));
    open_array(&mut out, "Float64", "Radius", 1);
    for &i in &order {
        push_num(&mut out, p.radius[i]);
        out.push('\n');
    }
    close_array(&mut out);
    int_array(&mut out, "Int32", "speciesType", order.iter().map(|&i| i64::from(p.species[i])));
    int_array(&mut out, "Int32", "Id", order.iter().map(|&i| i64::from(p.id[i])));
    out.push_str("   </PointData>\n");

    out.push_str("   <Cells>\n");
    int_array(&mut out, "Int64", "connectivity", 0..n as i64);
    int_array(&mut out, "Int64", "offsets", 1..=n as i64);
    int_array(&mut out, "UInt8", "types", std::iter::repeat_n(i64::from(VTK_VERTEX), n));
    out.push_str("   </Cells>\n");
    footer(&mut out);
    out
}

// ---------------------------------------------------------------------------------------------
// Walls
// ---------------------------------------------------------------------------------------------

/// Write the wall surfaces of `sim` to `path` as a `.vtu` file (see the module documentation).
pub fn write_walls(sim: &Simulation, path: &Path) -> Result<()> {
    let text = walls_vtu(sim)?;
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// The text of the wall `.vtu` file; an error if the domain box is not finite.
pub fn walls_vtu(sim: &Simulation) -> Result<String> {
    let (lo, hi) = display_box(sim)?;
    let mesh = WallMesh::build(&sim.walls, &lo, &hi);
    let (np, nc) = (mesh.points.len(), mesh.offsets.len());
    let mut out = String::with_capacity(100 * np + 2000);
    header(&mut out, sim);
    let _ = writeln!(out, "  <Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nc}\">");
    out.push_str("   <Points>\n");
    vec3_array(&mut out, "Position", mesh.points.iter().copied());
    out.push_str("   </Points>\n");
    out.push_str("   <PointData Scalars=\"wallId\">\n");
    int_array(&mut out, "Int32", "wallId", mesh.wall.iter().map(|&w| w as i64));
    out.push_str("   </PointData>\n");
    out.push_str("   <Cells>\n");
    int_array(&mut out, "Int64", "connectivity", mesh.connectivity.iter().map(|&c| c as i64));
    int_array(&mut out, "Int64", "offsets", mesh.offsets.iter().map(|&c| c as i64));
    int_array(&mut out, "UInt8", "types", std::iter::repeat_n(i64::from(VTK_POLYGON), nc));
    out.push_str("   </Cells>\n");
    footer(&mut out);
    Ok(out)
}

/// The box walls are clipped to: the domain [`domain_min`, `domain_max`], with every axis of zero
/// extent (2D scenes, flat domains) widened on both sides by the largest particle diameter, or
/// by 10% of the largest extent when there are no particles.
///
/// [`domain_min`]: Simulation::domain_min
/// [`domain_max`]: Simulation::domain_max
pub fn display_box(sim: &Simulation) -> Result<(Vec3, Vec3)> {
    let (a, b) = (sim.domain_min, sim.domain_max);
    if !(crate::math::is_finite(&a) && crate::math::is_finite(&b)) {
        return Err(Error::invalid("domain", "walls are drawn inside the domain, which must be finite"));
    }
    let (mut lo, mut hi) = (a.inf(&b), a.sup(&b));
    let extent = (hi - lo).max();
    let (_, r_max) = sim.particles.radius_range();
    let pad = if r_max > 0.0 {
        2.0 * r_max
    } else if extent > 0.0 {
        0.1 * extent
    } else {
        0.5
    };
    for k in 0..3 {
        if hi[k] - lo[k] <= 1e-9 * extent {
            lo[k] -= pad;
            hi[k] += pad;
        }
    }
    Ok((lo, hi))
}

/// The surface of one wall inside the box [lo, hi], as convex planar polygons in the lab frame.
///
/// * InfiniteWall: the plane ∩ the box.
/// * IntersectionOfWalls: each face clipped by the other faces (in the wall frame), moved to the
///   lab frame with the wall's position and orientation, and clipped to the box.
/// * AxisymmetricIntersectionOfWalls: each face of the profile is a line in the (r, z) half-plane,
///   clipped by the other faces, by r ≥ 0, by the box projected on the axis and on the radius,
///   and by the displayed segments (intervals of the axial coordinate z = (x − position)·axis,
///   the profile's z; an unpaired last value is ignored); each piece is revolved about the axis
///   into [`SECTORS`] quads, which are clipped to the box.
///
/// Points on the box faces are kept (the box is widened by 10⁻⁹ of its diagonal), so a wall that
/// lies on a face of the domain is drawn.
pub fn wall_polygons(wall: &Wall, lo: &Vec3, hi: &Vec3) -> Vec<Vec<Vec3>> {
    let eps = 1e-9 * (hi - lo).norm();
    let lo = lo - Vec3::repeat(eps);
    let hi = hi + Vec3::repeat(eps);
    let polys = match &wall.shape {
        WallShape::Infinite { normal } => vec![plane_in_box(normal, &wall.position, &lo, &hi)],
        WallShape::Intersection(p) => {
            // The box in the wall frame (a box around the rotated lab box), then back to the lab.
            let (mut wlo, mut whi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            for c in corners(&lo, &hi) {
                let w = wall.orientation.rotate_back(c - wall.position);
                wlo = wlo.inf(&w);
                whi = whi.sup(&w);
            }
            p.face_polygons(&(wlo - Vec3::repeat(eps)), &(whi + Vec3::repeat(eps)))
                .into_iter()
                .map(|face| {
                    let lab: Vec<Vec3> = face.iter().map(|v| wall.position + wall.orientation.rotate(*v)).collect();
                    clip_to_box(lab, &lo, &hi)
                })
                .collect()
        }
        WallShape::Axisymmetric(a) => {
            axisymmetric_polygons(a, &wall.position, &wall.orientation.axis(), &lo, &hi, SECTORS)
        }
    };
    polys.into_iter().filter(|p| p.len() >= 3).collect()
}

/// See [`wall_polygons`]; `lo`, `hi` are already widened. The quads are clipped to a box
/// widened once more by 10⁻⁹ of its diagonal, so that a surface that ends on the box (the axial
/// range comes from the box) is not cut by rounding.
fn axisymmetric_polygons(
    a: &Axisymmetric,
    origin: &Vec3,
    axis: &Vec3,
    lo: &Vec3,
    hi: &Vec3,
    sectors: usize,
) -> Vec<Vec<Vec3>> {
    let Some(axis) = axis.try_normalize(0.0) else {
        return Vec::new();
    };
    // The box seen from the axis: axial range and largest radius.
    let (mut z_lo, mut z_hi, mut r_hi) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for c in corners(lo, hi) {
        let p = c - origin;
        let z = p.dot(&axis);
        z_lo = z_lo.min(z);
        z_hi = z_hi.max(z);
        r_hi = r_hi.max((p - axis * z).norm());
    }
    // Constraints m·(r, z) ≥ c of the displayed region.
    let mut bounds = vec![([1.0, 0.0], 0.0), ([-1.0, 0.0], -r_hi), ([0.0, 1.0], z_lo), ([0.0, -1.0], -z_hi)];
    let faces: Vec<([f64; 2], f64)> = a
        .profile
        .faces
        .iter()
        .map(|f| {
            let m = [f.normal.x, f.normal.z];
            (m, m[0] * f.point.x + m[1] * f.point.z)
        })
        .collect();
    let segments: Vec<[f64; 2]> = a
        .displayed_segments
        .chunks_exact(2)
        .filter(|s| !(s[0].is_nan() || s[1].is_nan()))
        .map(|s| [s[0], s[1]])
        .collect();

    let e1 = any_perpendicular(&axis);
    let e2 = axis.cross(&e1);
    let ring: Vec<Vec3> = (0..sectors)
        .map(|k| {
            let (s, c) = (2.0 * PI * k as f64 / sectors as f64).sin_cos();
            e1 * c + e2 * s
        })
        .collect();
    let at = |r: f64, z: f64, k: usize| origin + axis * z + ring[k % sectors] * r.max(0.0);
    let margin = Vec3::repeat(1e-9 * (hi - lo).norm());
    let (clip_lo, clip_hi) = (lo - margin, hi + margin);

    let mut out = Vec::new();
    for (i, &(m, c)) in faces.iter().enumerate() {
        let len = (m[0] * m[0] + m[1] * m[1]).sqrt();
        if len <= 1e-12 {
            continue; // a face with no (r, z) normal has no line in the profile
        }
        // The face line: q(t) = q0 + t d.
        let q0 = [m[0] * c / (len * len), m[1] * c / (len * len)];
        let d = [-m[1] / len, m[0] / len];
        bounds.truncate(4);
        bounds.extend(faces.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, f)| *f));
        let Some(full) = clip_line(&q0, &d, &bounds, [f64::NEG_INFINITY, f64::INFINITY]) else {
            continue;
        };
        let pieces: Vec<[f64; 2]> = if segments.is_empty() {
            vec![full]
        } else {
            segments
                .iter()
                .filter_map(|s| clip_line(&q0, &d, &[([0.0, 1.0], s[0]), ([0.0, -1.0], -s[1])], full))
                .collect()
        };
        for [t0, t1] in pieces {
            if t1 - t0 <= 1e-12 * (r_hi + z_hi - z_lo) {
                continue;
            }
            let (r0, z0) = (q0[0] + t0 * d[0], q0[1] + t0 * d[1]);
            let (r1, z1) = (q0[0] + t1 * d[0], q0[1] + t1 * d[1]);
            for k in 0..sectors {
                let quad = vec![at(r0, z0, k), at(r0, z0, k + 1), at(r1, z1, k + 1), at(r1, z1, k)];
                out.push(clip_to_box(quad, &clip_lo, &clip_hi));
            }
        }
    }
    out
}

/// The parameter interval [t0, t1] ⊂ `range` of the line q0 + t d where every m·q ≥ c holds
/// (Liang–Barsky), or `None` if it is empty.
fn clip_line(q0: &[f64; 2], d: &[f64; 2], bounds: &[([f64; 2], f64)], range: [f64; 2]) -> Option<[f64; 2]> {
    let [mut t0, mut t1] = range;
    for &(m, c) in bounds {
        let md = m[0] * d[0] + m[1] * d[1];
        let s = m[0] * q0[0] + m[1] * q0[1] - c; // constraint: md t + s ≥ 0
        if md.abs() <= 1e-15 {
            if s < 0.0 {
                return None;
            }
        } else if md > 0.0 {
            t0 = t0.max(-s / md);
        } else {
            t1 = t1.min(-s / md);
        }
        if t0.is_nan() || t1.is_nan() || t0 > t1 {
            return None;
        }
    }
    Some([t0, t1])
}

/// The eight corners of the box [lo, hi].
fn corners(lo: &Vec3, hi: &Vec3) -> impl Iterator<Item = Vec3> {
    let (lo, hi) = (*lo, *hi);
    (0..8).map(move |k| {
        Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// The part of a convex polygon inside the box [lo, hi].
fn clip_to_box(mut poly: Vec<Vec3>, lo: &Vec3, hi: &Vec3) -> Vec<Vec3> {
    for k in 0..3 {
        let mut e = Vec3::zeros();
        e[k] = 1.0;
        poly = clip(&poly, &e, lo[k]);
        poly = clip(&poly, &(-e), -hi[k]);
    }
    poly
}

/// Area of a planar polygon (Newell's formula).
fn polygon_area(poly: &[Vec3]) -> f64 {
    let mut n = Vec3::zeros();
    for i in 0..poly.len() {
        n += poly[i].cross(&poly[(i + 1) % poly.len()]);
    }
    0.5 * n.norm()
}

/// The wall polygons of a scene as a VTK mesh: points shared within a wall where they coincide.
struct WallMesh {
    points: Vec<Vec3>,
    /// Index of the wall each point belongs to.
    wall: Vec<u32>,
    connectivity: Vec<u64>,
    /// End of each cell in `connectivity`.
    offsets: Vec<u64>,
}

impl WallMesh {
    fn build(walls: &[Wall], lo: &Vec3, hi: &Vec3) -> Self {
        let mut mesh = WallMesh { points: Vec::new(), wall: Vec::new(), connectivity: Vec::new(), offsets: Vec::new() };
        let min_area = 1e-18 * (hi - lo).norm_squared();
        for (w, wall) in walls.iter().enumerate() {
            let mut index: HashMap<[u64; 3], u64> = HashMap::new();
            for poly in wall_polygons(wall, lo, hi) {
                let area = polygon_area(&poly);
                if area.is_nan() || area <= min_area {
                    continue;
                }
                let mut ids: Vec<u64> = Vec::with_capacity(poly.len());
                for v in &poly {
                    let key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
                    let id = *index.entry(key).or_insert_with(|| {
                        mesh.points.push(*v);
                        mesh.wall.push(w as u32);
                        mesh.points.len() as u64 - 1
                    });
                    if ids.last() != Some(&id) {
                        ids.push(id);
                    }
                }
                while ids.len() > 1 && ids.first() == ids.last() {
                    ids.pop();
                }
                if ids.len() >= 3 {
                    mesh.connectivity.extend_from_slice(&ids);
                    mesh.offsets.push(mesh.connectivity.len() as u64);
                }
            }
        }
        mesh
    }
}

// ---------------------------------------------------------------------------------------------
// Collections and the ParaView script
// ---------------------------------------------------------------------------------------------

/// A ParaView `.pvd` collection with one DataSet per (time, file) entry; file names are relative
/// to the `.pvd` file's directory.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut out = pvd_head();
    for (t, file) in entries {
        out.push_str(&pvd_entry(*t, file));
    }
    out.push_str(PVD_TAIL);
    out
}

/// Start of a `.pvd` file, up to the first entry.
pub fn pvd_head() -> String {
    String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n <Collection>\n",
    )
}

/// One `<DataSet>` line of a `.pvd` file.
pub fn pvd_entry(t: f64, file: &str) -> String {
    let mut out = String::from("  <DataSet timestep=\"");
    push_num(&mut out, t);
    let _ = writeln!(out, "\" group=\"\" part=\"0\" file=\"{}\"/>", xml_escape(file));
    out
}

/// End of a `.pvd` file; new entries are written over it, followed by it again.
pub const PVD_TAIL: &str = " </Collection>\n</VTKFile>\n";

/// A Python script `<name>.py` that shows the output in ParaView: run
/// `paraview --script=<name>.py` or `pvpython <name>.py`. It opens `<name>.pvd` (particles drawn
/// as spheres of their radius, coloured by the velocity magnitude) and `<name>Wall.pvd` (walls,
/// semi-transparent) where they exist, next to the script.
pub fn paraview_script(sim: &Simulation) -> String {
    let camera = if sim.system_dimensions == 2 {
        "# 2D: look along -z\nview.InteractionMode = '2D'\nview.CameraPosition = [0.0, 0.0, 1.0]\n\
         view.CameraFocalPoint = [0.0, 0.0, 0.0]\nview.CameraViewUp = [0.0, 1.0, 0.0]\n"
    } else {
        "# 3D: look from the front (-y), z up\nview.CameraPosition = [0.3, -1.0, 0.4]\n\
         view.CameraFocalPoint = [0.0, 0.0, 0.0]\nview.CameraViewUp = [0.0, 0.0, 1.0]\n"
    };
    SCRIPT.replace("@NAME@", &py_string(&sim.name)).replace("@CAMERA@\n", camera)
}

const SCRIPT: &str = r#"# ParaView loader for the dem output @NAME@, written by dem.
#
#   paraview --script=THIS_FILE      (GUI)
#   pvpython THIS_FILE               (then e.g. SaveScreenshot('frame.png') or Interact())
#
# The .pvd files are looked up next to this script. Property names as in ParaView 5.10 and later.
import os
from paraview.simple import *

NAME = @NAME@
try:
    HERE = os.path.dirname(os.path.abspath(__file__))
except NameError:  # exec'd without a file name: use the working directory
    HERE = os.getcwd()

view = GetActiveViewOrCreate('RenderView')

# Particles: spheres scaled by Radius (the glyph sphere has radius 0.5, hence ScaleFactor 2),
# coloured by the magnitude of Velocity.
particle_file = os.path.join(HERE, NAME + '.pvd')
if os.path.exists(particle_file):
    particles = PVDReader(FileName=particle_file)
    RenameSource(NAME + ' particles', particles)
    spheres = Glyph(Input=particles, GlyphType='Sphere')
    spheres.ScaleArray = ['POINTS', 'Radius']
    spheres.ScaleFactor = 2.0
    spheres.GlyphMode = 'All Points'
    spheres.GlyphType.ThetaResolution = 16
    spheres.GlyphType.PhiResolution = 16
    RenameSource(NAME + ' spheres', spheres)
    sphere_display = Show(spheres, view)
    ColorBy(sphere_display, ('POINTS', 'Velocity', 'Magnitude'))
    sphere_display.RescaleTransferFunctionToDataRange(True, False)
    sphere_display.SetScalarBarVisibility(view, True)

# Walls: surfaces, semi-transparent.
wall_file = os.path.join(HERE, NAME + 'Wall.pvd')
if os.path.exists(wall_file):
    walls = PVDReader(FileName=wall_file)
    RenameSource(NAME + ' walls', walls)
    wall_display = Show(walls, view)
    ColorBy(wall_display, None)
    wall_display.Opacity = 0.3

GetAnimationScene().UpdateAnimationUsingDataTimeSteps()
@CAMERA@
view.ResetCamera()
Render()
"#;

/// A single-quoted Python string literal for s.
fn py_string(s: &str) -> String {
    let mut out = String::from("'");
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\'' => out.push_str("\\'"),
            c if c.is_control() => {
                let _ = write!(out, "\\U{:08x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('\'');
    out
}

// ---------------------------------------------------------------------------------------------
// XML pieces
// ---------------------------------------------------------------------------------------------

/// XML declaration, the time comment, the root elements and the FieldData with TIME and CYCLE.
fn header(out: &mut String, sim: &Simulation) {
    out.push_str("<?xml version=\"1.0\"?>\n<!-- time ");
    push_num(out, sim.time);
    out.push_str("-->\n");
    out.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    out.push_str(" <UnstructuredGrid>\n  <FieldData>\n");
    out.push_str("   <DataArray type=\"Float64\" Name=\"TIME\" NumberOfTuples=\"1\" format=\"ascii\">");
    push_num(out, sim.time);
    out.push_str("</DataArray>\n");
    let _ = writeln!(
        out,
        "   <DataArray type=\"Int64\" Name=\"CYCLE\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
        sim.steps
    );
    out.push_str("  </FieldData>\n");
}

fn footer(out: &mut String) {
    out.push_str("  </Piece>\n </UnstructuredGrid>\n</VTKFile>\n");
}

fn open_array(out: &mut String, ty: &str, name: &str, components: usize) {
    let _ = write!(out, "    <DataArray type=\"{ty}\" Name=\"{name}\"");
    if components != 1 {
        let _ = write!(out, " NumberOfComponents=\"{components}\"");
    }
    out.push_str(" format=\"ascii\">\n");
}

fn close_array(out: &mut String) {
    out.push_str("    </DataArray>\n");
}

/// A Float64 array of 3-vectors, one per line.
fn vec3_array(out: &mut String, name: &str, values: impl Iterator<Item = Vec3>) {
    open_array(out, "Float64", name, 3);
    for v in values {
        push_num(out, v.x);
        out.push(' ');
        push_num(out, v.y);
        out.push(' ');
        push_num(out, v.z);
        out.push('\n');
    }
    close_array(out);
}

/// An integer array, up to 20 values per line.
fn int_array(out: &mut String, ty: &str, name: &str, values: impl Iterator<Item = i64>) {
    open_array(out, ty, name, 1);
    let mut count = 0;
    for v in values {
        let _ = write!(out, "{v}");
        count += 1;
        out.push(if count % 20 == 0 { '\n' } else { ' ' });
    }
    if count % 20 != 0 {
        out.pop();
        out.push('\n');
    }
    close_array(out);
}

/// The shortest text that reads back to x (fixed notation for 1e-5 ≤ |x| < 1e16, else
/// scientific); -0 is written as 0.
fn push_num(out: &mut String, x: f64) {
    if x == 0.0 {
        out.push('0');
    } else if (1e-5..1e16).contains(&x.abs()) {
        // the digits of `{x}`, from ryu (in this range [`format::write_exact`] writes fixed
        // notation, as `{x}` does)
        format::write_exact(out, x);
    } else {
        let _ = write!(out, "{x:e}");
    }
}

/// Escape the five XML special characters for an attribute value.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Quat, vec3};
    use crate::particles::ParticleData;
    use crate::species::{Species, SpeciesKind};
    use crate::walls::Polytope;

    fn scene() -> Simulation {
        let mut sim = Simulation::new("VtkTest");
        for density in [2000.0, 3000.0] {
            let mut s = Species::new(SpeciesKind::LinearViscoelastic);
            s.density = density;
            s.contact.stiffness = 100.0;
            sim.species.push(s);
        }
        sim
    }

    fn add(sim: &mut Simulation, x: Vec3, v: Vec3, w: Vec3, r: f64, species: usize) -> usize {
        let p =
            ParticleData { position: x, velocity: v, angular_velocity: w, radius: r, species, ..Default::default() };
        sim.add_particle(&p).unwrap()
    }

    // ---- a minimal XML reader, enough to check the structure of what we write ----

    #[derive(Debug, Default)]
    struct El {
        name: String,
        attrs: Vec<(String, String)>,
        children: Vec<El>,
        text: String,
    }

    impl El {
        fn attr(&self, k: &str) -> Option<&str> {
            self.attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
        }
        fn all<'a>(&'a self, name: &str, out: &mut Vec<&'a El>) {
            if self.name == name {
                out.push(self);
            }
            for c in &self.children {
                c.all(name, out);
            }
        }
        fn find(&self, name: &str) -> Vec<&El> {
            let mut v = Vec::new();
            self.all(name, &mut v);
            v
        }
        fn array(&self, name: &str) -> &El {
            self.find("DataArray").into_iter().find(|a| a.attr("Name") == Some(name)).unwrap()
        }
        fn numbers(&self) -> Vec<f64> {
            self.text.split_ascii_whitespace().map(|s| s.parse().unwrap()).collect()
        }
    }

    fn unescape(s: &str) -> String {
        s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&apos;", "'").replace("&amp;", "&")
    }

    /// Parse a well-formed XML document (declaration, comments, elements, text); panics on
    /// mismatched tags or anything after the root element.
    fn parse_xml(s: &str) -> El {
        let mut stack = vec![El::default()];
        let mut rest = s;
        while !rest.is_empty() {
            if let Some(r) = rest.strip_prefix("<?") {
                rest = &r[r.find("?>").unwrap() + 2..];
            } else if let Some(r) = rest.strip_prefix("<!--") {
                let end = r.find("-->").unwrap();
                assert!(!r[..end].contains("--"), "'--' inside a comment");
                rest = &r[end + 3..];
            } else if let Some(r) = rest.strip_prefix("</") {
                let end = r.find('>').unwrap();
                let el = stack.pop().unwrap();
                assert_eq!(el.name, r[..end].trim(), "mismatched closing tag");
                stack.last_mut().unwrap().children.push(el);
                rest = &r[end + 1..];
            } else if let Some(r) = rest.strip_prefix('<') {
                let end = r.find('>').unwrap();
                let (tag, closed) = match r[..end].strip_suffix('/') {
                    Some(t) => (t, true),
                    None => (&r[..end], false),
                };
                let (name, mut attrs_text) = tag.split_once(char::is_whitespace).unwrap_or((tag, ""));
                let mut el = El { name: name.to_string(), ..Default::default() };
                loop {
                    attrs_text = attrs_text.trim_start();
                    if attrs_text.is_empty() {
                        break;
                    }
                    let (k, v) = attrs_text.split_once("=\"").expect("attribute without a quoted value");
                    let close = v.find('"').unwrap();
                    assert!(!v[..close].contains('<'), "'<' in an attribute value");
                    el.attrs.push((k.trim().to_string(), unescape(&v[..close])));
                    attrs_text = &v[close + 1..];
                }
                if closed {
                    stack.last_mut().unwrap().children.push(el);
                } else {
                    stack.push(el);
                }
                rest = &r[end + 1..];
            } else {
                let end = rest.find('<').unwrap_or(rest.len());
                stack.last_mut().unwrap().text.push_str(&rest[..end]);
                rest = &rest[end..];
            }
        }
        let mut doc = stack.pop().unwrap();
        assert!(stack.is_empty(), "unclosed elements");
        assert_eq!(doc.children.len(), 1, "one root element");
        assert!(doc.text.trim().is_empty(), "text outside the root element");
        doc.children.pop().unwrap()
    }

    // ---- particles ----

    #[test]
    fn particles_read_back_with_vtkio() {
        let mut sim = scene();
        add(&mut sim, vec3(0.1, 0.2, 0.3), vec3(1.0, -2.0, 0.5), vec3(0.0, 0.0, 3.0), 0.005, 0);
        add(&mut sim, vec3(1.0 / 3.0, 0.5, 1e-7), vec3(0.0, 0.0, -1e-20), vec3(1.0, 2.0, 3.0), 0.0075, 1);
        add(&mut sim, vec3(0.9, 0.8, 0.7), Vec3::zeros(), Vec3::zeros(), 0.006, 1);
        // a reordered storage must still come out in id order
        sim.particles.permute(&[2, 0, 1], false);
        sim.time = 0.125;
        sim.steps = 1250;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("VtkTestParticle_0.vtu");
        write_particles(&sim, &path).unwrap();

        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("<?xml version=\"1.0\"?>\n<!-- time 0.125-->\n"));
        let doc = parse_xml(&text);
        assert_eq!(doc.attr("type"), Some("UnstructuredGrid"));
        assert_eq!(doc.array("TIME").numbers(), vec![0.125]);
        assert_eq!(doc.array("CYCLE").numbers(), vec![1250.0]);

        let vtk = vtkio::Vtk::import(&path).unwrap();
        let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("not an unstructured grid")
        };
        let piece = pieces[0].load_piece_data(None).unwrap();
        assert_eq!(piece.num_points(), 3);
        let points: Vec<f64> = piece.points.cast_into().unwrap();
        assert_eq!(&points[..6], &[0.1, 0.2, 0.3, 1.0 / 3.0, 0.5, 1e-7]);
        let vtkio::model::VertexNumbers::XML { connectivity, offsets } = &piece.cells.cell_verts else { panic!() };
        assert_eq!(connectivity, &[0, 1, 2]);
        assert_eq!(offsets, &[1, 2, 3]);
        assert!(piece.cells.types.iter().all(|t| *t == vtkio::model::CellType::Vertex));

        let mut arrays = HashMap::new();
        for a in &piece.data.point {
            let vtkio::model::Attribute::DataArray(a) = a else { panic!("field attribute") };
            arrays.insert(a.name.clone(), (a.elem.num_comp(), a.data.clone()));
        }
        let mut names: Vec<&str> = arrays.keys().map(|s| s.as_str()).collect();
        names.sort();
        assert_eq!(names, ["AngularVelocity", "Id", "Radius", "Velocity", "speciesType"]);
        let get = |n: &str| -> (u32, Vec<f64>) { (arrays[n].0, arrays[n].1.cast_into().unwrap()) };
        assert_eq!(get("Velocity"), (3, vec![1.0, -2.0, 0.5, 0.0, 0.0, -1e-20, 0.0, 0.0, 0.0]));
        assert_eq!(get("AngularVelocity"), (3, vec![0.0, 0.0, 3.0, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0]));
        assert_eq!(get("Radius"), (1, vec![0.005, 0.0075, 0.006]));
        assert_eq!(get("speciesType"), (1, vec![0.0, 1.0, 1.0]));
        assert_eq!(get("Id"), (1, vec![0.0, 1.0, 2.0]));
        assert!(matches!(arrays["Id"].1, vtkio::model::IOBuffer::I32(_)));
        assert!(matches!(arrays["Radius"].1, vtkio::model::IOBuffer::F64(_)));
    }

    #[test]
    fn no_particles_is_still_a_valid_file() {
        let sim = scene();
        let doc = parse_xml(&particles_vtu(&sim));
        assert_eq!(doc.find("Piece")[0].attr("NumberOfPoints"), Some("0"));
        assert!(doc.array("Radius").numbers().is_empty());
    }

    #[test]
    fn io_errors_name_the_file() {
        let sim = scene();
        let path = Path::new("/nonexistent-dir/x.vtu");
        let e = write_particles(&sim, path).unwrap_err();
        assert!(e.to_string().contains("/nonexistent-dir/x.vtu"), "{e}");
    }

    #[test]
    fn numbers_are_exact_and_short() {
        let mut s = String::new();
        for x in [0.0, -0.0, 0.1, 1.0 / 3.0, 1e-7, -2.5e20, 123456.0] {
            push_num(&mut s, x);
            s.push(' ');
        }
        assert_eq!(s, "0 0 0.1 0.3333333333333333 1e-7 -2.5e20 123456 ");
    }

    // ---- walls ----

    /// The wall file of `sim` parsed: the polygons (as point lists) and the wallId of each point.
    fn wall_file(sim: &Simulation) -> (Vec<Vec<Vec3>>, Vec<i64>) {
        let doc = parse_xml(&walls_vtu(sim).unwrap());
        let pts = doc.array("Position").numbers();
        let points: Vec<Vec3> = pts.chunks(3).map(|c| vec3(c[0], c[1], c[2])).collect();
        let conn = doc.array("connectivity").numbers();
        let offsets = doc.array("offsets").numbers();
        let types = doc.array("types").numbers();
        assert_eq!(types.len(), offsets.len());
        assert!(types.iter().all(|&t| t == 7.0));
        let ids: Vec<i64> = doc.array("wallId").numbers().iter().map(|&x| x as i64).collect();
        assert_eq!(ids.len(), points.len());
        let piece = &doc.find("Piece")[0];
        assert_eq!(piece.attr("NumberOfPoints").unwrap().parse::<usize>().unwrap(), points.len());
        assert_eq!(piece.attr("NumberOfCells").unwrap().parse::<usize>().unwrap(), offsets.len());
        let mut start = 0;
        let mut polys = Vec::new();
        for &end in &offsets {
            let end = end as usize;
            polys.push(conn[start..end].iter().map(|&i| points[i as usize]).collect());
            start = end;
        }
        (polys, ids)
    }

    #[test]
    fn floor_in_unit_box_is_one_unit_square() {
        let mut sim = scene();
        sim.add_wall(Wall::infinite(vec3(0.0, 0.0, -1.0), Vec3::zeros()).unwrap()).unwrap();
        let (polys, ids) = wall_file(&sim);
        assert_eq!(polys.len(), 1);
        assert_eq!(polys[0].len(), 4);
        assert!((polygon_area(&polys[0]) - 1.0).abs() < 1e-6);
        assert!(polys[0].iter().all(|p| p.z == 0.0));
        assert_eq!(ids, vec![0; 4]);
        // the file also reads with vtkio
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.vtu");
        write_walls(&sim, &path).unwrap();
        let vtk = vtkio::Vtk::import(&path).unwrap();
        let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = vtk.data else { panic!() };
        let piece = pieces[0].load_piece_data(None).unwrap();
        assert_eq!(piece.num_points(), 4);
        assert_eq!(piece.cells.types, vec![vtkio::model::CellType::Polygon]);
    }

    #[test]
    fn a_wall_outside_the_domain_is_not_drawn_and_ids_follow_walls() {
        let mut sim = scene();
        sim.add_wall(Wall::infinite(vec3(0.0, 0.0, 1.0), vec3(0.0, 0.0, 2.0)).unwrap()).unwrap();
        sim.add_wall(Wall::infinite(vec3(-1.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0)).unwrap()).unwrap();
        sim.add_wall(Wall::infinite(vec3(1.0, 1.0, 0.0), vec3(0.5, 0.5, 0.0)).unwrap()).unwrap();
        let (polys, ids) = wall_file(&sim);
        assert_eq!(polys.len(), 2);
        assert!((polygon_area(&polys[0]) - 1.0).abs() < 1e-6);
        assert!((polygon_area(&polys[1]) - 2f64.sqrt()).abs() < 1e-6);
        assert_eq!(ids, vec![1, 1, 1, 1, 2, 2, 2, 2]);
    }

    #[test]
    fn flat_domain_is_widened() {
        let mut sim = scene();
        sim.domain_max = vec3(1.0, 1.0, 0.0);
        add(&mut sim, vec3(0.5, 0.5, 0.0), Vec3::zeros(), Vec3::zeros(), 0.01, 0);
        sim.add_wall(Wall::infinite(vec3(0.0, -1.0, 0.0), Vec3::zeros()).unwrap()).unwrap();
        let (lo, hi) = display_box(&sim).unwrap();
        assert_eq!((lo.z, hi.z), (-0.02, 0.02));
        assert_eq!((lo.x, hi.x), (0.0, 1.0));
        let (polys, _) = wall_file(&sim);
        assert_eq!(polys.len(), 1);
        assert!((polygon_area(&polys[0]) - 0.04).abs() < 1e-6);
        // no particles: 10% of the largest extent
        sim.particles.clear();
        assert_eq!(display_box(&sim).unwrap().1.z, 0.1);
        sim.domain_max.x = f64::INFINITY;
        assert!(write_walls(&sim, Path::new("unused.vtu")).is_err());
    }

    /// The obstacle of T8: [0.125, 0.375] × [0.125, 0.375], infinite in z.
    fn square() -> Polytope {
        let mut p = Polytope::default();
        p.add_plane(vec3(-1.0, 0.0, 0.0), vec3(0.375, 0.0, 0.0)).unwrap();
        p.add_plane(vec3(1.0, 0.0, 0.0), vec3(0.125, 0.0, 0.0)).unwrap();
        p.add_plane(vec3(0.0, -1.0, 0.0), vec3(0.0, 0.375, 0.0)).unwrap();
        p.add_plane(vec3(0.0, 1.0, 0.0), vec3(0.0, 0.125, 0.0)).unwrap();
        p
    }

    #[test]
    fn t8_square_obstacle_is_four_rectangles() {
        let mut sim = scene();
        sim.domain_max = vec3(0.5, 0.5, 0.0);
        add(&mut sim, vec3(0.05, 0.05, 0.0), Vec3::zeros(), Vec3::zeros(), 0.005, 0);
        sim.add_wall(Wall::intersection(square())).unwrap();
        let (polys, ids) = wall_file(&sim);
        assert_eq!(polys.len(), 4);
        assert!(ids.iter().all(|&i| i == 0));
        for p in &polys {
            assert_eq!(p.len(), 4);
            // 0.25 wide, 2 × 0.01 high (the flat domain widened by a diameter)
            assert!((polygon_area(p) - 0.25 * 0.02).abs() < 1e-9, "{}", polygon_area(p));
            for v in p {
                assert!(v.x > 0.125 - 1e-9 && v.x < 0.375 + 1e-9 && v.y > 0.125 - 1e-9 && v.y < 0.375 + 1e-9);
                assert!((v.z.abs() - 0.01).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn rotated_prism_is_drawn_rotated() {
        // T12-like: a square prism about the z axis through (0.25, 0.25, 0), rotated 0.3 rad.
        let pts = [vec3(0.1, -0.1, 0.0), vec3(-0.1, -0.1, 0.0), vec3(-0.1, 0.1, 0.0), vec3(0.1, 0.1, 0.0)];
        let mut wall = Wall::intersection(Polytope::create_prism(&pts).unwrap());
        let centre = vec3(0.25, 0.25, 0.0);
        wall.position = centre;
        wall.set_orientation(Quat::from_axis_angle(Vec3::z(), 0.3));
        let mut sim = scene();
        sim.domain_max = vec3(0.5, 0.5, 0.1);
        sim.add_wall(wall.clone()).unwrap();
        let (polys, _) = wall_file(&sim);
        assert_eq!(polys.len(), 4);
        let corners: Vec<Vec3> = pts.iter().map(|p| centre + wall.orientation.rotate(*p)).collect();
        let (s, c) = 0.3f64.sin_cos();
        assert!((corners[0] - vec3(0.25 + 0.1 * c + 0.1 * s, 0.25 + 0.1 * s - 0.1 * c, 0.0)).norm() < 1e-12);
        for p in &polys {
            assert_eq!(p.len(), 4);
            assert!((polygon_area(p) - 0.2 * 0.1).abs() < 1e-9);
            for v in p {
                // every vertex is a rotated corner, at the bottom or the top of the domain
                let near = corners.iter().any(|q| (vec3(v.x, v.y, 0.0) - q).norm() < 1e-9);
                assert!(near, "{v:?} is not a rotated corner");
                assert!(v.z.abs() < 1e-9 || (v.z - 0.1).abs() < 1e-9);
            }
        }
    }

    fn cylinder(radius: f64, segments: Vec<f64>) -> Wall {
        let mut profile = Polytope::default();
        profile.add_plane(vec3(1.0, 0.0, 0.0), vec3(radius, 0.0, 0.0)).unwrap();
        let mut w = Wall::axisymmetric(Axisymmetric { profile, displayed_segments: segments });
        w.position = vec3(0.05, 0.05, 0.0);
        w
    }

    #[test]
    fn axisymmetric_cylinder_is_revolved() {
        let mut sim = scene();
        sim.domain_max = vec3(0.1, 0.1, 0.3);
        sim.add_wall(cylinder(0.05, vec![])).unwrap();
        let (polys, ids) = wall_file(&sim);
        assert_eq!(polys.len(), SECTORS);
        assert_eq!(ids.len(), 2 * SECTORS, "points are shared between neighbouring quads");
        let mut area = 0.0;
        for p in &polys {
            assert_eq!(p.len(), 4);
            area += polygon_area(p);
            for v in p {
                assert!(((v.x - 0.05).hypot(v.y - 0.05) - 0.05).abs() < 1e-12);
                assert!(v.z.abs() < 1e-9 || (v.z - 0.3).abs() < 1e-9);
            }
        }
        // a 36-gon prism of circumradius 0.05 and height 0.3
        let perimeter = SECTORS as f64 * 2.0 * 0.05 * (PI / SECTORS as f64).sin();
        assert!((area - perimeter * 0.3).abs() < 1e-9);
    }

    #[test]
    fn displayed_segments_limit_the_axial_range() {
        let mut sim = scene();
        sim.domain_max = vec3(0.1, 0.1, 0.3);
        sim.add_wall(cylinder(0.05, vec![f64::NEG_INFINITY, 0.1, 0.2, 0.25])).unwrap();
        let (polys, _) = wall_file(&sim);
        assert_eq!(polys.len(), 2 * SECTORS);
        let zs: Vec<f64> = polys.iter().flatten().map(|v| v.z).collect();
        for z in zs {
            assert!([0.0, 0.1, 0.2, 0.25].iter().any(|e| (z - e).abs() < 1e-9), "{z}");
        }
    }

    #[test]
    fn axisymmetric_funnel_with_a_tilted_axis() {
        // A cone r = z (half-angle 45°), solid outside, cut below z = 0.2 by a second face;
        // axis along x through the box centre.
        let mut profile = Polytope::default();
        profile.add_plane(vec3(1.0, 0.0, -1.0), Vec3::zeros()).unwrap();
        profile.add_plane(vec3(0.0, 0.0, 1.0), vec3(0.0, 0.0, 0.2)).unwrap();
        let mut wall = Wall::axisymmetric(Axisymmetric { profile, displayed_segments: vec![] });
        wall.position = vec3(0.0, 0.5, 0.5);
        wall.set_orientation(Quat::from_normal(Vec3::x()));
        let polys = wall_polygons(&wall, &Vec3::zeros(), &vec3(1.0, 1.0, 1.0));
        assert!(!polys.is_empty());
        for v in polys.iter().flatten() {
            let r = (v.y - 0.5).hypot(v.z - 0.5);
            // on the cone (r = x ≥ 0.2; a point clipped by the box lies on a flat facet, down to
            // cos(π/N) of the radius) or on the annulus x = 0.2, r ≥ 0.2 (the solid is r ≥ z ≥ 0.2)
            let facet = (PI / SECTORS as f64).cos();
            let on_cone = r < v.x + 1e-9 && r > facet * v.x - 1e-9 && v.x > 0.2 - 1e-9;
            let on_disc = (v.x - 0.2).abs() < 1e-9 && r > 0.2 - 1e-9;
            assert!(on_cone || on_disc, "{v:?}");
            assert!(v.iter().all(|c| (-1e-8..=1.0 + 1e-8).contains(c)), "{v:?} outside the box");
        }
    }

    // ---- collections and script ----

    #[test]
    fn pvd_lists_every_dataset() {
        let entries =
            vec![(0.0, "a_0.vtu".to_string()), (0.5, "a_1.vtu".to_string()), (1e-7, "b&\"c\".vtu".to_string())];
        let doc = parse_xml(&pvd(&entries));
        assert_eq!(doc.attr("type"), Some("Collection"));
        let sets = doc.find("DataSet");
        assert_eq!(sets.len(), 3);
        assert_eq!(sets[1].attr("timestep"), Some("0.5"));
        assert_eq!(sets[1].attr("file"), Some("a_1.vtu"));
        assert_eq!(sets[2].attr("timestep").unwrap().parse::<f64>().unwrap(), 1e-7);
        assert_eq!(sets[2].attr("file"), Some("b&\"c\".vtu"));
        assert!(parse_xml(&pvd(&[])).find("DataSet").is_empty());
    }

    /// `paraview.simple` replaced by a stub that accepts everything and prints the calls it gets.
    const PARAVIEW_STUB: &str = r#"
class _Any:
    def __getattr__(self, name):
        value = _Any()
        object.__setattr__(self, name, value)
        return value
    def __call__(self, *args, **kwargs):
        return _Any()

def _function(name):
    def call(*args, **kwargs):
        print('CALL', name, kwargs.get('FileName', ''))
        return _Any()
    return call

__all__ = ['GetActiveViewOrCreate', 'PVDReader', 'RenameSource', 'Glyph', 'Show', 'ColorBy',
           'GetAnimationScene', 'Render']
for _name in __all__:
    globals()[_name] = _function(_name)
"#;

    fn python3_available() -> bool {
        let out = std::process::Command::new("python3").arg("--version").output();
        out.is_ok_and(|o| o.status.success())
    }

    #[test]
    fn paraview_script_is_python() {
        if !python3_available() {
            eprintln!("python3 not found: skipping the syntax check");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        for (name, dims) in [("Tutorial1", 3), ("it's a \\ name", 2)] {
            let mut sim = scene();
            sim.name = name.to_string();
            sim.system_dimensions = dims;
            let text = paraview_script(&sim);
            assert!(text.contains("PVDReader") && text.contains("'Radius'") && !text.contains('@'));
            let path = dir.path().join(format!("s{dims}.py"));
            std::fs::write(&path, &text).unwrap();
            let check = "import ast,sys; t=ast.parse(open(sys.argv[1]).read()); \
                         print([n.value.value for n in t.body if isinstance(n, ast.Assign) \
                         and getattr(n.targets[0], 'id', '') == 'NAME'][0])";
            let out = std::process::Command::new("python3").arg("-c").arg(check).arg(&path).output().unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            assert_eq!(String::from_utf8_lossy(&out.stdout).trim_end(), name);
        }
    }

    #[test]
    fn paraview_script_runs_against_a_stub_paraview() {
        if !python3_available() {
            eprintln!("python3 not found: skipping the run");
            return;
        }
        let stub = tempfile::tempdir().unwrap();
        std::fs::create_dir(stub.path().join("paraview")).unwrap();
        std::fs::write(stub.path().join("paraview/__init__.py"), "").unwrap();
        std::fs::write(stub.path().join("paraview/simple.py"), PARAVIEW_STUB).unwrap();
        let out_dir = tempfile::tempdir().unwrap();
        let sim = scene();
        let script = out_dir.path().join("VtkTest.py");
        std::fs::write(&script, paraview_script(&sim)).unwrap();
        let run = || {
            let out = std::process::Command::new("python3")
                .arg(&script)
                .env("PYTHONPATH", stub.path())
                .current_dir(stub.path()) // not the script's directory
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            String::from_utf8(out.stdout).unwrap()
        };
        // nothing written yet: nothing opened, still renders
        let calls = run();
        assert!(!calls.contains("PVDReader") && calls.contains("CALL Render"), "{calls}");
        std::fs::write(out_dir.path().join("VtkTest.pvd"), pvd(&[])).unwrap();
        std::fs::write(out_dir.path().join("VtkTestWall.pvd"), pvd(&[])).unwrap();
        let calls = run();
        let dir = out_dir.path().display();
        assert!(calls.contains(&format!("CALL PVDReader {dir}/VtkTest.pvd")), "{calls}");
        assert!(calls.contains(&format!("CALL PVDReader {dir}/VtkTestWall.pvd")), "{calls}");
        assert!(calls.contains("CALL Glyph") && calls.trim_end().ends_with("CALL Render"), "{calls}");
    }
}
