// A frictional periodic scene for the MPI tests: particles cross every brick face and both
// periodic boundaries. 1200 spheres with sliding and rolling friction (all three springs) fly
// at up to 1 m/s through a box periodic in x and y (120 r long in x, so the bricks are cut along
// x), between a floor and a lid, over a few fixed spheres; gravity pulls along x and down, so
// the flow runs over the fixed ones around the box. Outputs every 1000 steps, restarts included.

sim.name = "crossing";
let r = 1.0e-3;
sim.x_max = 120.0 * r;
sim.y_max = 20.0 * r;
sim.z_max = 40.0 * r;
sim.gravity = vec3(3.0, 0.0, -9.81);
sim.add_periodic_boundary(vec3(1.0, 0.0, 0.0), 0.0, sim.x_max);
sim.add_periodic_boundary(vec3(0.0, 1.0, 0.0), 0.0, sim.y_max);

let s = LinearViscoelasticFrictionSpecies();
s.density = 2500.0;
let m = s.mass_from_radius(r);
s.set_stiffness_and_restitution_coefficient(1000.0, 0.8, m);
s.sliding_stiffness = 2.0 / 7.0 * s.stiffness;
s.sliding_friction_coefficient = 0.5;
s.rolling_stiffness = 2.0 / 5.0 * s.stiffness;
s.rolling_friction_coefficient = 0.1;
sim.add_species(s);
sim.time_step = sim.species(0).collision_time(m) / 50.0;
const steps = 20000;
sim.time_max = steps * sim.time_step;
sim.set_random_seed(7);

let floor = InfiniteWall();
floor.species = sim.species(0);
floor.set(vec3(0.0, 0.0, -1.0), vec3(0.0, 0.0, 0.0));
sim.add_wall(floor);
let lid = InfiniteWall();
lid.species = sim.species(0);
lid.set(vec3(0.0, 0.0, 1.0), vec3(0.0, 0.0, sim.z_max));
sim.add_wall(lid);

// fixed spheres on the floor, on a coarse grid
let p = SphericalParticle();
p.species = sim.species(0);
p.radius = 1.5 * r;
p.fixed = true;
for j in 0..2 {
    for i in 0..12 {
        p.position = vec3((i + 0.5) * 10.0 * r, (j + 0.5) * 10.0 * r, 1.5 * r);
        sim.add_particle(p);
    }
}

// the moving ones: a jittered lattice of spacing 2.5 r, random radii and velocities
let p = SphericalParticle();
p.species = sim.species(0);
let placed = 0;
let k = 0;
while placed < 1200 {
    let i = k % 45;
    let j = (k / 45) % 7;
    let l = k / 315;
    k += 1;
    p.radius = sim.random(0.8 * r, r);
    p.position = vec3((i + 0.5) * 2.6 * r, (j + 0.5) * 2.6 * r, 5.0 * r + l * 2.6 * r);
    p.velocity = vec3(sim.random(-1.0, 1.0), sim.random(-1.0, 1.0), sim.random(-1.0, 1.0));
    sim.add_particle(p);
    placed += 1;
}

sim.save_count = 1000;
sim.data_file.file_type = ONE_FILE;
sim.fstat_file.file_type = ONE_FILE;
sim.ene_file.file_type = ONE_FILE;
sim.restart_file.file_type = ONE_FILE;
sim.particles_write_vtk = true;
