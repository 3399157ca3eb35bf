// A dense settled packing (ACCURACY.md, stability in many-particle scenes): n frictionless
// spheres, radii uniform in [0.9, 1.1] mm, rain from a loose lattice onto a floor in a box
// periodic in x and y and settle under gravity for `develop` steps, to about 6 contacts per
// particle (a frictionless packing is isostatic: Z = 2 x 3). `dem study --scene
// examples/packing.rhai --stability` measures its largest stable dt against the single-contact
// limit; `dem bench examples/packing.rhai` times it.

const n = 2000;                    // particles
const steps = 2000;                // timed steps (dem bench)
const develop = 100000;            // settling steps (about 0.45 s), cached

let r = 1.0e-3;                    // mean radius (m)
let spacing = 2.5e-3;              // lattice spacing of the initial state
let side = 10.0 * spacing;         // 10 x 10 columns
let layers = (n / 100.0).ceiling().to_int();

sim.name = `packing-${n}`;
sim.gravity = vec3(0.0, 0.0, -9.81);
sim.x_max = side;
sim.y_max = side;
sim.z_max = (layers + 2) * spacing;  // open top: the domain only sizes outputs

// linear spring-dashpot, k = 1000 N/m, restitution 0.5 for a pair of mean particles
let species = LinearViscoelasticSpecies();
species.density = 2500.0;
let m = species.mass_from_radius(r);
species.set_stiffness_and_restitution_coefficient(1000.0, 0.5, m);
sim.add_species(species);
sim.time_step = "auto";
sim.set_random_seed(6);

sim.add_periodic_boundary(vec3(1.0, 0.0, 0.0), 0.0, side);
sim.add_periodic_boundary(vec3(0.0, 1.0, 0.0), 0.0, side);
let floor = InfiniteWall();
floor.species = sim.species(0);
floor.set(vec3(0.0, 0.0, -1.0), vec3(0.0, 0.0, 0.0));
sim.add_wall(floor);

let p = SphericalParticle();
p.species = sim.species(0);
let placed = 0;
let k = 0;
while placed < n {
    for j in 0..10 {
        for i in 0..10 {
            if placed < n {
                p.radius = sim.random(0.9 * r, 1.1 * r);
                p.position = vec3((i + 0.5) * spacing, (j + 0.5) * spacing, (k + 1) * spacing);
                p.velocity = vec3(sim.random(-0.1, 0.1), sim.random(-0.1, 0.1), sim.random(-0.1, 0.1));
                sim.add_particle(p);
                placed += 1;
            }
        }
    }
    k += 1;
}
sim.time_max = (develop + steps) * sim.time_step;   // "auto" resolves: t_c,min/50
sim.file_type = NO_FILE;
