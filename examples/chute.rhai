// Benchmark scene "chute-N" (shared/bench/chute.md), the same scene run in LAMMPS and LIGGGHTS
// (examples/peers/): N monodisperse frictional spheres flowing down a rough plane inclined at
// 24 degrees, periodic in x (the flow) and y, over one layer of fixed spheres. `dem bench
// chute-8000` develops the flow (`develop` steps, cached) and times `steps` more; `dem run
// examples/chute.rhai --set n=64000` runs it from the lattice.

const n = 8000;                    // flowing particles
const steps = 10000;               // timed steps
const develop = 20000;             // steps that develop the flow before the timed ones

let r = 1.0e-3;                    // radius (m)
let d = 2.0 * r;
// chute-8000: 20 d x 10 d, chute-64000: 40 d x 40 d; any other N: a square of N/40 d^2 (40 layers)
let box = if n == 8000 { [20, 10] } else if n == 64000 { [40, 40] } else {
    let side = (n / 40.0).sqrt().round().to_int().max(2);
    [side, side]
};
let lx = box[0] * d;
let ly = box[1] * d;

sim.name = `chute-${n}`;
let theta = 24.0 * PI() / 180.0;
sim.gravity = vec3(sin(theta), 0.0, -cos(theta)) * 9.81;
sim.x_max = lx;
sim.y_max = ly;
sim.z_max = 60.0 * d;              // open top: the domain only sizes outputs
sim.add_periodic_boundary(vec3(1.0, 0.0, 0.0), 0.0, lx);
sim.add_periodic_boundary(vec3(0.0, 1.0, 0.0), 0.0, ly);

// Hooke normal spring-dashpot, k = 1000 N/m, e = 0.88 for a flowing pair (m_eff = m/2); a
// tangential spring k_t = 2/7 k with history, no tangential dashpot, Coulomb mu = 0.5
let k = 1000.0;
let flowing = LinearViscoelasticSlidingFrictionSpecies();
flowing.density = 2500.0;
let m = flowing.mass_from_radius(r);
flowing.set_stiffness_and_restitution_coefficient(k, 0.88, m);
flowing.sliding_stiffness = 2.0 / 7.0 * k;
flowing.sliding_friction_coefficient = 0.5;
let gamma = flowing.dissipation;
let base = LinearViscoelasticSlidingFrictionSpecies();
base.density = 2500.0;
base.stiffness = k;
base.dissipation = gamma;
base.sliding_stiffness = 2.0 / 7.0 * k;
base.sliding_friction_coefficient = 0.5;
sim.add_species(flowing);
sim.add_species(base);
// LAMMPS' gran/hooke/history damps by m_eff gamma_n with m_eff = m against a frozen partner:
// twice the dissipation of a flowing pair, so the same physics needs it here too
let mixed = sim.mixed_species(0, 1);
mixed.stiffness = k;
mixed.dissipation = 2.0 * gamma;
mixed.sliding_stiffness = 2.0 / 7.0 * k;
mixed.sliding_friction_coefficient = 0.5;

sim.time_step = sim.species(0).collision_time(m) / 50.0;
sim.time_max = (develop + steps) * sim.time_step;
sim.set_random_seed(24);

// the rough base: fixed spheres at z = r on a hexagonal lattice (rows offset by half a spacing,
// an even number of rows so the lattice is periodic), jittered in-plane by up to 0.1 r. The
// spacing is at least 2.3 r: the jitter moves two neighbours together by up to 0.2 sqrt(2) r,
// so they never overlap.
let nx = (lx / (2.3 * r)).floor().to_int();
let ax = lx / nx;
let row_min = (5.29 * r * r - 0.25 * ax * ax).max(0.0).sqrt();
let ny = (ly / row_min).floor().to_int();
ny -= ny % 2;
let ay = ly / ny;
let p = SphericalParticle();
p.radius = r;
p.species = sim.species(1);
p.fixed = true;
for j in 0..ny {
    for i in 0..nx {
        let x = (i + 0.5 * (j % 2)) * ax + sim.random(-0.1 * r, 0.1 * r);
        let y = (j + 0.5) * ay + sim.random(-0.1 * r, 0.1 * r);
        p.position = vec3(x, y, r);
        sim.add_particle(p);
    }
}

// the flowing particles: a simple cubic lattice of spacing at least 1.05 d from z = 3 r up,
// layer by layer until there are n, velocities uniform in [-0.1, 0.1] m/s per component
let p = SphericalParticle();
p.radius = r;
p.species = sim.species(0);
let cx = (lx / (1.05 * d)).floor().to_int();
let cy = (ly / (1.05 * d)).floor().to_int();
let sx = lx / cx;
let sy = ly / cy;
let placed = 0;
let layer = 0;
while placed < n {
    for j in 0..cy {
        for i in 0..cx {
            if placed < n {
                p.position = vec3((i + 0.5) * sx, (j + 0.5) * sy, 3.0 * r + layer * 1.05 * d);
                p.velocity = vec3(sim.random(-0.1, 0.1), sim.random(-0.1, 0.1), sim.random(-0.1, 0.1));
                sim.add_particle(p);
                placed += 1;
            }
        }
    }
    layer += 1;
}

// no output during the run (a final state dump is allowed)
sim.file_type = NO_FILE;
