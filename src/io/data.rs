//! `.data` files (xballs format; `DPMBase::outputXBallsData`). One block per saved step: a header
//! line, then one line per particle in id order.
//!
//! * 3D, format 14: header `N t xmin ymin zmin xmax ymax zmax `, particle line
//!   `x y z vx vy vz r eulerX eulerY eulerZ wx wy wz info`.
//! * 2D, format 8: header `N t xmin ymin xmax ymax `, particle line `x y vx vy r angleZ -wz info`.
//!
//! Positions have 15 significant digits, everything else 10; info is the species index.
//!
//! [`read_data`] reads the first block of a `.data` file as MercuryDPM's `readDataFile` does
//! (`DPMBase::readNextDataFile`). The header is `N t xmin ymin zmin xmax ymax zmax` (8 tokens) or
//! `N t xmin ymin xmax ymax` (6 tokens, 2D; z_min = z_max = 0), followed by N particle lines in
//! one of MercuryDPM's formats, told apart by the header and the column count:
//!
//! * 14 columns (3D header): `x y z vx vy vz r eulerX eulerY eulerZ wx wy wz info`, orientation
//!   from the Euler angles ([`Quat::from_euler`]);
//! * 8 columns (2D header): `x y vx vy r angleZ -wz info`, so ω = (0, 0, −column 7) and the
//!   orientation has `angle_z()` = angleZ (z and v_z are 0);
//! * 7 or 8 columns (3D header, format 7): `x z y vx vz vy r [info]` (MercuryDPM reads y and z in
//!   this order), no rotation;
//! * 15 columns (3D header): `x y z vx vy vz r eulerX eulerY eulerZ wx wy wz info species`.
//!
//! `info` is the species index only with `read_species` (`-readSpeciesFromDataFile`); otherwise
//! particle i keeps the species and the fixed flag of the existing particle i (if there was one)
//! and further particles get species 0.

use super::push_g;
use crate::error::{Error, Result};
use crate::math::format::{self, parse_f64};
use crate::math::{Quat, Vec3, is_finite};
use crate::particles::ParticleData;
use crate::simulation::Simulation;

/// xballs format number for the simulation's system dimensions.
pub fn format_number(sim: &Simulation) -> u32 {
    if sim.system_dimensions == 3 { 14 } else { 8 }
}

/// One block of the `.data` file for the current state.
pub fn block(sim: &Simulation) -> String {
    let p = &sim.particles;
    let mut s = String::with_capacity(64 + 160 * p.len());
    s.push_str(&p.len().to_string());
    s.push(' ');
    push_g(&mut s, sim.time, 10);
    let (lo, hi) = (sim.domain_min, sim.domain_max);
    if sim.system_dimensions == 3 {
        for v in [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z] {
            push_g(&mut s, v, 10);
        }
    } else {
        for v in [lo.x, lo.y, hi.x, hi.y] {
            push_g(&mut s, v, 10);
        }
    }
    s.push('\n');
    for i in p.in_id_order() {
        let (x, v, w) = (p.pos[i], p.vel[i], p.angular_velocity_of(i));
        let info = p.species[i] as f64;
        match sim.system_dimensions {
            3 => {
                for k in 0..3 {
                    push_g(&mut s, x[k], 15);
                }
                for k in 0..3 {
                    push_g(&mut s, v[k], 10);
                }
                push_g(&mut s, p.radius[i], 10);
                let e = p.orientation_of(i).euler();
                for k in 0..3 {
                    push_g(&mut s, e[k], 10);
                }
                for k in 0..3 {
                    push_g(&mut s, w[k], 10);
                }
            }
            2 => {
                push_g(&mut s, x.x, 15);
                push_g(&mut s, x.y, 15);
                push_g(&mut s, v.x, 10);
                push_g(&mut s, v.y, 10);
                push_g(&mut s, p.radius[i], 10);
                push_g(&mut s, p.orientation_of(i).angle_z(), 10);
                push_g(&mut s, -w.z, 10);
            }
            _ => {
                push_g(&mut s, x.x, 15);
                s.push_str("0 ");
                push_g(&mut s, v.x, 10);
                s.push_str("0 ");
                push_g(&mut s, p.radius[i], 10);
                s.push_str("0 0 ");
            }
        }
        format::write_g(&mut s, info, 10);
        s.push('\n');
    }
    s
}

/// Read the first block of a `.data` file into `sim` (see the module documentation): the
/// particles are replaced (with their contacts), the time and the domain are set from the header.
/// Errors name `source` and the line; on error `sim` is unchanged.
pub fn read_data(sim: &mut Simulation, text: &str, source: &str, read_species: bool) -> Result<()> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty());
    let Some((hno, header)) = lines.next() else {
        return Err(Error::parse(source, 1, "empty .data file: expected a header 'N t xmin ymin zmin xmax ymax zmax'"));
    };
    let err = |no: usize, msg: String| Error::parse(source, no, msg);
    let h: Vec<&str> = header.split_whitespace().collect();
    let three_d = match h.len() {
        8 => true,
        6 => false,
        k => {
            return Err(err(
                hno,
                format!(
                    "header has {k} values; expected 8 (N t xmin ymin zmin xmax ymax zmax) or 6 (N t xmin ymin xmax ymax)"
                ),
            ));
        }
    };
    let num = |no: usize, what: &str, tok: &str| -> Result<f64> {
        match parse_f64(tok) {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(err(no, format!("{what}: '{tok}' is not a finite number"))),
        }
    };
    let n = match h[0].parse::<usize>() {
        Ok(n) => n,
        Err(_) => match parse_f64(h[0]) {
            Some(x) if x >= 0.0 && x.fract() == 0.0 && x < 1e15 => x as usize,
            _ => {
                return Err(err(hno, format!("particle count N: '{}' is not a non-negative integer", h[0])));
            }
        },
    };
    let time = num(hno, "time", h[1])?;
    let mut dom = [0.0; 6];
    for (k, tok) in h[2..].iter().enumerate() {
        dom[k] = num(hno, "domain", tok)?;
    }
    let (lo, hi) = if three_d {
        (Vec3::new(dom[0], dom[1], dom[2]), Vec3::new(dom[3], dom[4], dom[5]))
    } else {
        (Vec3::new(dom[0], dom[1], 0.0), Vec3::new(dom[2], dom[3], 0.0))
    };

    let n_species = sim.species.len();
    let old = sim.particles.len();
    let mut columns: Option<usize> = None;
    let mut out = Vec::with_capacity(n.min(1 << 20));
    let mut line_nos = Vec::with_capacity(n.min(1 << 20));
    for i in 0..n {
        let Some((no, line)) = lines.next() else {
            let end = text.lines().count() + 1;
            return Err(err(end, format!("the header announces {n} particles but the file ends after {i}")));
        };
        let t: Vec<&str> = line.split_whitespace().collect();
        let cols = *columns.get_or_insert(t.len());
        let ok = if three_d { matches!(cols, 7 | 8 | 14 | 15) } else { cols == 8 };
        if !ok {
            let want = if three_d { "14 (format 14), 15, or 7/8 (format 7)" } else { "8 (format 8)" };
            return Err(err(no, format!("particle line has {cols} columns; expected {want}")));
        }
        if t.len() != cols {
            return Err(err(no, format!("particle line has {} columns, the first one has {cols}", t.len())));
        }
        let mut v = Vec::with_capacity(cols);
        for (k, tok) in t.iter().enumerate() {
            v.push(num(no, &format!("column {}", k + 1), tok)?);
        }
        let mut d = ParticleData::default();
        match (three_d, cols) {
            (false, _) => {
                d.position = Vec3::new(v[0], v[1], 0.0);
                d.velocity = Vec3::new(v[2], v[3], 0.0);
                d.radius = v[4];
                d.orientation = Quat::from_euler(Vec3::new(0.0, 0.0, -v[5]));
                d.angular_velocity = Vec3::new(0.0, 0.0, -v[6]);
            }
            (true, 7 | 8) => {
                d.position = Vec3::new(v[0], v[2], v[1]);
                d.velocity = Vec3::new(v[3], v[5], v[4]);
                d.radius = v[6];
            }
            _ => {
                d.position = Vec3::new(v[0], v[1], v[2]);
                d.velocity = Vec3::new(v[3], v[4], v[5]);
                d.radius = v[6];
                d.orientation = Quat::from_euler(Vec3::new(v[7], v[8], v[9]));
                d.angular_velocity = Vec3::new(v[10], v[11], v[12]);
            }
        }
        if read_species {
            if cols == 7 {
                return Err(err(no, "no species column to read (format 7 line without info)".into()));
            }
            let s = v[cols - 1];
            if !(s >= 0.0 && s.fract() == 0.0 && s < n_species as f64) {
                return Err(err(
                    no,
                    format!("species index {s} (last column) does not exist (there are {n_species} species)"),
                ));
            }
            d.species = s as usize;
        } else if let Some(slot) = sim.particles.index(i).filter(|_| i < old) {
            d.species = sim.particles.species[slot] as usize;
            d.fixed = sim.particles.is_fixed(slot);
        }
        if d.radius.is_nan() || d.radius <= 0.0 {
            return Err(err(no, format!("radius must be positive, got {}", d.radius)));
        }
        if d.species >= n_species {
            return Err(err(
                no,
                format!("species index {} does not exist: add a species before reading particles", d.species),
            ));
        }
        sim.check_mass(d.species, d.radius).map_err(|m| err(no, m))?;
        if !(is_finite(&d.position) && is_finite(&d.velocity) && is_finite(&d.angular_velocity)) {
            return Err(err(no, "position, velocity and angular velocity must be finite".into()));
        }
        out.push(d);
        line_nos.push(no);
    }

    let pos: Vec<Vec3> = out.iter().map(|d| d.position).collect();
    if let Some((i, j)) = crate::simulation::first_coincident(&pos) {
        let x = pos[i];
        return Err(err(
            line_nos[j],
            format!(
                "this particle and the one on line {} are both at ({}, {}, {}): coincident particles have no contact normal",
                line_nos[i], x.x, x.y, x.z
            ),
        ));
    }

    // everything read: replace the particles and forget their contacts
    sim.particles.clear();
    let c = &mut sim.contacts;
    c.wall_contacts.clear();
    c.prev_wall_contacts.clear();
    c.pending_pair_history.clear();
    c.forget_pair_records();
    sim.touch();
    for d in &out {
        sim.add_particle(d)?;
    }
    sim.time = time;
    sim.domain_min = lo;
    sim.domain_max = hi;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::species::{Species, SpeciesKind};

    fn sim_with_species(n: usize) -> Simulation {
        let mut sim = Simulation::new("data");
        for k in 0..n {
            let mut s = Species::new(SpeciesKind::LinearViscoelastic);
            s.density = 1000.0 + k as f64;
            s.contact.stiffness = 100.0;
            sim.species.push(s);
        }
        sim
    }

    fn parse_err(sim: &mut Simulation, text: &str, read_species: bool) -> (usize, String) {
        match read_data(sim, text, "bad.data", read_species) {
            Err(Error::Parse { path, line, msg }) => {
                assert_eq!(path, "bad.data");
                (line, msg)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn tutorial10_data_file() {
        let mut sim = crate::io::restart::from_str(
            "restart_version 1.0 name Tutorial10\nxMin 0 xMax 1 yMin 0 yMax 1 zMin 0 zMax 1\ntimeStep 1e-3 time 5 timeMax 10\nsystemDimensions 3\nSpecies 1\nLinearViscoelasticSpecies id 0 density 1.9098593 stiffness 2000 dissipation 10\nWalls 0\nBoundaries 0\nParticles 0\nInteractions 0\n",
            "t10",
        )
        .unwrap();
        read_data(&mut sim, "1 0 0 0 0 2 2 2\n1 1 1.5 0 0 0 0.5 0 0 0 0 0 0 0\n", "Tutorial10.ini.data", false)
            .unwrap();
        assert_eq!(sim.particles.len(), 1);
        let p = sim.particles.data(0);
        assert_eq!(
            (p.position, p.velocity, p.radius, p.species, p.fixed),
            (vec3(1.0, 1.0, 1.5), Vec3::zeros(), 0.5, 0, false)
        );
        assert_eq!(p.orientation, Quat::IDENTITY);
        assert_eq!(sim.time, 0.0);
        assert_eq!((sim.domain_min, sim.domain_max), (Vec3::zeros(), vec3(2.0, 2.0, 2.0)));
        // density 1.9098593 = 1 / (4/3 π 0.5³): mass 1
        assert!((sim.particles.mass[0] - 1.0).abs() < 1e-7);
    }

    fn scene(dims: u8) -> Simulation {
        let mut sim = sim_with_species(2);
        sim.system_dimensions = dims;
        sim.time = 0.123456789;
        sim.domain_min = vec3(-1.0, -0.5, 0.0);
        sim.domain_max = vec3(1.0, 0.5, if dims == 3 { 2.0 } else { 0.0 });
        for k in 0..7 {
            let f = k as f64;
            let z = if dims == 3 { 0.3 + 0.01 * f } else { 0.0 };
            let d = ParticleData {
                position: vec3(0.1 * f - 0.3, 0.123456789012345 * f.sin(), z),
                velocity: vec3(f.cos(), -0.5 * f, if dims == 3 { 1e-7 * f } else { 0.0 }),
                angular_velocity: if dims == 3 { vec3(f, -2.0 * f, 0.5) } else { vec3(0.0, 0.0, 3.0 - f) },
                orientation: if dims == 3 {
                    Quat::from_axis_angle(vec3(1.0, f, -2.0), 0.4 * f)
                } else {
                    Quat::from_axis_angle(Vec3::z(), 0.3 * f - 1.0)
                },
                radius: 0.01 + 0.001 * f,
                species: k % 2,
                fixed: k == 3,
                ..Default::default()
            };
            sim.add_particle(&d).unwrap();
        }
        sim
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300) || (a - b).abs() < 1e-300
    }

    #[test]
    fn own_blocks_read_back() {
        for dims in [3u8, 2] {
            let sim = scene(dims);
            let text = block(&sim);
            let mut back = sim_with_species(2);
            back.system_dimensions = dims;
            read_data(&mut back, &text, "own.data", true).unwrap();
            assert_eq!(back.particles.len(), sim.particles.len());
            assert!(close(back.time, sim.time, 1e-9));
            assert_eq!((back.domain_min, back.domain_max), (sim.domain_min, sim.domain_max));
            let v = vec3(0.3, -0.7, 0.2);
            for i in 0..sim.particles.len() {
                let (a, b) = (sim.particles.data(i), back.particles.data(i));
                for k in 0..3 {
                    assert!(close(a.position[k], b.position[k], 1e-14), "{dims}D position {i}");
                    assert!((a.velocity[k] - b.velocity[k]).abs() <= 1e-9 * a.velocity.norm(), "{dims}D velocity {i}");
                    assert!(
                        (a.angular_velocity[k] - b.angular_velocity[k]).abs() <= 1e-9 * a.angular_velocity.norm(),
                        "{dims}D ω {i}"
                    );
                }
                assert!(close(a.radius, b.radius, 1e-9));
                assert_eq!(a.species, b.species, "species from the info column");
                assert!((a.orientation.rotate(v) - b.orientation.rotate(v)).norm() < 1e-8, "{dims}D orientation {i}");
            }
        }
    }

    #[test]
    fn species_and_fixed_kept_without_read_species() {
        let mut sim = scene(3);
        let text = block(&sim).replace(" 1\n", " 0\n"); // info column all 0
        read_data(&mut sim, &text, "same.data", false).unwrap();
        assert_eq!(sim.particles.species, vec![0, 1, 0, 1, 0, 1, 0]);
        assert!(sim.particles.is_fixed(3) && !sim.particles.is_fixed(2));
        // more particles than before: the new one gets species 0
        let mut sim = scene(3);
        let mut lines: Vec<&str> = text.lines().collect();
        let header = lines[0].replacen('7', "8", 1);
        lines[0] = &header;
        // a copy of a line, moved (coincident particles are an error)
        let extra = format!("9 {}", lines[2].split_once(' ').unwrap().1);
        lines.push(&extra);
        read_data(&mut sim, &lines.join("\n"), "more.data", false).unwrap();
        assert_eq!(sim.particles.len(), 8);
        assert_eq!(sim.particles.species[7], 0);
        assert!(!sim.particles.is_fixed(7));
        assert!(!sim.forces_valid());
    }

    #[test]
    fn formats_7_and_15() {
        let mut sim = sim_with_species(2);
        read_data(
            &mut sim,
            "2 1.5 0 0 0 1 1 1\n0.1 0.3 0.2 1 3 2 0.05 1\n0.5 0.6 0.7 0 0 0 0.05 0\n",
            "f7.data",
            false,
        )
        .unwrap();
        let p = sim.particles.data(0);
        assert_eq!((p.position, p.velocity, p.radius), (vec3(0.1, 0.2, 0.3), vec3(1.0, 2.0, 3.0), 0.05));
        assert_eq!(sim.time, 1.5);
        let mut sim = sim_with_species(2);
        read_data(&mut sim, "1 0 0 0 0 1 1 1\n0.1 0.2 0.3 1 2 3 0.05 0 0 0.5 4 5 6 0 1\n", "f15.data", true).unwrap();
        let p = sim.particles.data(0);
        assert_eq!((p.angular_velocity, p.species), (vec3(4.0, 5.0, 6.0), 1));
        assert!((p.orientation.euler().z - 0.5).abs() < 1e-15);
    }

    #[test]
    fn errors_name_the_line() {
        let mut sim = scene(3);
        let before = block(&sim);
        let cases: &[(&str, bool, usize, &str)] = &[
            ("", false, 1, "empty"),
            ("1 0 0 0\n", false, 1, "header has 4 values"),
            ("x 0 0 0 0 1 1 1\n", false, 1, "particle count"),
            ("1.5 0 0 0 0 1 1 1\n", false, 1, "particle count"),
            ("1 nan 0 0 0 1 1 1\n", false, 1, "time"),
            ("2 0 0 0 0 1 1 1\n1 1 1 0 0 0 0.5 0 0 0 0 0 0 0\n", false, 3, "file ends after 1"),
            ("1 0 0 0 0 1 1 1\n1 1 1 0 0 0 0.5 0 0 0\n", false, 2, "10 columns"),
            (
                "2 0 0 0 0 1 1 1\n1 1 1 0 0 0 0.5 0 0 0 0 0 0 0\n1 1 1 0 0 0 0.5 0 0 0 0 0 0\n",
                false,
                3,
                "the first one has 14",
            ),
            ("1 0 0 0 0 1 1 1\n1 1 abc 0 0 0 0.5 0 0 0 0 0 0 0\n", false, 2, "column 3"),
            ("1 0 0 0 0 1 1 1\n1 1 1 0 0 0 -0.5 0 0 0 0 0 0 0\n", false, 2, "radius"),
            ("1 0 0 0 0 1 1 1\n1 1 1 0 0 0 0.5 0 0 0 0 0 0 5\n", true, 2, "species index 5"),
            ("1 0 0 0 0 1 1 1\n1 1 1 0 0 0 0.5 0 0 0 0 0 0 0.5\n", true, 2, "species index 0.5"),
            ("1 0 0 0 1 1\n1 1 0 0 0.5 0 0\n", false, 2, "expected 8 (format 8)"),
        ];
        for &(text, rs, line, want) in cases {
            let (l, msg) = parse_err(&mut sim, text, rs);
            assert_eq!(l, line, "{text:?}: {msg}");
            assert!(msg.contains(want), "{text:?}: {msg}");
            assert_eq!(block(&sim), before, "unchanged after an error");
        }
        // truncated blocks never panic
        for cut in 0..before.len() {
            let mut s = sim_with_species(2);
            let _ = read_data(&mut s, &before[..cut], "cut", cut % 2 == 0);
        }
    }
}
