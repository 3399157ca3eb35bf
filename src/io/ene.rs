//! `.ene` files (`DPMBase::writeEneHeader`, `writeEneTimeStep`): right-aligned columns of width
//! 16, so the tutorials' gnuplot lines `using 1:3` (kinetic energy) and `using 1:8` (centre of
//! mass z) work:
//! `time gravitEnergy traKineticEnergy rotKineticEnergy elasticEnergy centerOfMassX centerOfMassY centerOfMassZ`.

use crate::math::format;
use crate::simulation::Simulation;

/// Column names, in order.
pub const COLUMNS: [&str; 8] = [
    "time",
    "gravitEnergy",
    "traKineticEnergy",
    "rotKineticEnergy",
    "elasticEnergy",
    "centerOfMassX",
    "centerOfMassY",
    "centerOfMassZ",
];

const WIDTH: usize = 16;

/// The header line (each name plus a space, right-aligned in 16 characters).
pub fn header() -> String {
    let mut s = String::new();
    for c in COLUMNS {
        s.push_str(&format!("{:>WIDTH$}", format!("{c} ")));
    }
    s.push('\n');
    s
}

/// The values of [`COLUMNS`] for the current state.
pub fn values(sim: &Simulation) -> [f64; 8] {
    let e = sim.energies();
    [
        sim.time,
        e.gravitational,
        e.kinetic,
        e.rotational,
        e.elastic,
        e.center_of_mass.x,
        e.center_of_mass.y,
        e.center_of_mass.z,
    ]
}

/// One line for the current state.
pub fn line(sim: &Simulation) -> String {
    let cells: Vec<String> = values(sim).iter().map(|&v| format!("{:>WIDTH$}", format::g(v, 10))).collect();
    let mut s = cells.join(" ");
    s.push('\n');
    s
}

/// Column index (0-based) of a column name or a 1-based number as gnuplot counts.
pub fn column_index(name: &str) -> Option<usize> {
    if let Ok(k) = name.parse::<usize>() {
        return (1..=COLUMNS.len()).contains(&k).then(|| k - 1);
    }
    COLUMNS.iter().position(|c| c.eq_ignore_ascii_case(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_matches_mercury_layout() {
        assert!(
            header().starts_with("           time    gravitEnergy traKineticEnergy rotKineticEnergy   elasticEnergy ")
        );
        assert_eq!(column_index("traKineticEnergy"), Some(2));
        assert_eq!(column_index("8"), Some(7));
        assert_eq!(column_index("nonsense"), None);
    }
}
