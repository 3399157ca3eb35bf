// A chute for the MPI tests whose lists age by the flow beyond its common drift (no wall: only
// the pairs rely on the displacements). ~720 frictional spheres start at 1 m/s down a rough
// base of fixed spheres inclined at 24 degrees, periodic in x (the flow, 32 d long, so the
// bricks are cut across it and the flow crosses every face) and y; 4000 steps carry them ~9 d.
// Outputs every 500 steps, restarts included.

sim.name = "chute";
let r = 1.0e-3;
let d = 2.0 * r;
let lx = 32.0 * d;
let ly = 4.0 * d;
let theta = 24.0 * PI() / 180.0;
sim.gravity = vec3(sin(theta), 0.0, -cos(theta)) * 9.81;
sim.x_max = lx;
sim.y_max = ly;
sim.z_max = 20.0 * d;
sim.add_periodic_boundary(vec3(1.0, 0.0, 0.0), 0.0, lx);
sim.add_periodic_boundary(vec3(0.0, 1.0, 0.0), 0.0, ly);

let s = LinearViscoelasticSlidingFrictionSpecies();
s.density = 2500.0;
let m = s.mass_from_radius(r);
s.set_stiffness_and_restitution_coefficient(1000.0, 0.88, m);
s.sliding_stiffness = 2.0 / 7.0 * s.stiffness;
s.sliding_friction_coefficient = 0.5;
sim.add_species(s);
sim.time_step = sim.species(0).collision_time(m) / 50.0;
sim.time_max = 4000.0 * sim.time_step;
sim.set_random_seed(24);

// the rough base: fixed spheres at z = r, rows offset by half a spacing, jittered in-plane
let nx = (lx / (2.3 * r)).floor().to_int();
let ax = lx / nx;
let ny = 4;
let ay = ly / ny;
let p = SphericalParticle();
p.radius = r;
p.species = sim.species(0);
p.fixed = true;
for j in 0..ny {
    for i in 0..nx {
        let x = (i + 0.5 * (j % 2)) * ax + sim.random(-0.1 * r, 0.1 * r);
        let y = (j + 0.5) * ay + sim.random(-0.1 * r, 0.1 * r);
        p.position = vec3(x, y, r);
        sim.add_particle(p);
    }
}

// the flowing ones: a lattice of spacing 1.05 d from z = 3 r up, 1 m/s down the chute
let p = SphericalParticle();
p.radius = r;
p.species = sim.species(0);
let cx = (lx / (1.05 * d)).floor().to_int();
let cy = (ly / (1.05 * d)).floor().to_int();
for l in 0..8 {
    for j in 0..cy {
        for i in 0..cx {
            p.position = vec3((i + 0.5) * lx / cx, (j + 0.5) * ly / cy, 3.0 * r + l * 1.05 * d);
            p.velocity = vec3(1.0 + sim.random(-0.1, 0.1), sim.random(-0.1, 0.1), sim.random(-0.1, 0.1));
            sim.add_particle(p);
        }
    }
}

sim.save_count = 500;
sim.data_file.file_type = ONE_FILE;
sim.fstat_file.file_type = ONE_FILE;
sim.ene_file.file_type = ONE_FILE;
sim.restart_file.file_type = ONE_FILE;
sim.particles_write_vtk = true;
