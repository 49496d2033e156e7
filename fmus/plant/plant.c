/*
 * The robot plant: Talos in MuJoCo behind the cosot runtime's kernel hooks.
 *
 * The model (resources/talos/talos.xml with its meshes) is loaded from the
 * resource folder the importer passes; libmujoco sits next to this binary.
 * Joint vectors are in pinocchio order, which the generated MJCF keeps for
 * MuJoCo's joints and actuators (q[k] = qpos[7 + k], v[k] = qvel[6 + k],
 * actuator k drives joint k).
 *
 * One doStep of h runs h / timestep physics steps. With the default integrator
 * (implicitfast) each is mj_step2 (actuation, constraint forces, integration)
 * then mj_step1 (positions and velocities at the new time), which is exactly
 * mj_step split in two. So after a doStep positions, velocities, the CoM and the
 * poses are at t + h, while the force/torque readings (and the ZMP computed from
 * them) are those of the last physics step, one timestep older, as a real
 * sensor's latency. With RK4 (parameter integrator = 1, for the free-floating
 * studies, where its O(dt^4) error keeps the momentum) whole mj_steps run and a
 * final mj_forward gives every output at t + h.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "cosot_runtime.h"
#include "model_layout.h"

#define NJ CS_N_Y_Q /* the joints, from the entity's ports (models/robot/plant.py) */

enum { LEFT = 0, RIGHT = 1 };

typedef struct {
    mjModel *m;
    mjData *d;
    double gravity; /* [m/s2] |g| of the MJCF made from the robot model (models/robot/talos.py) */
    int base_body;
    int sole_site[2], hand_site[2];
    int foot_force[2], foot_torque[2], wrist_force[2], wrist_torque[2]; /* sensor addresses */
    int ankle_site[2], wrist_site[2], tool_body[2];
    int mocap[2], weld[2];
    int floor_geom;
    int state_size;
    int warnings; /* MuJoCo warning count at the last check */
} plant;

static const char *SIDE[2] = {"left", "right"};

static int find(cs_instance *inst, const mjModel *m, int type, const char *name) {
    int id = mj_name2id(m, type, name);
    if (id < 0) CS_LOG_ERROR(inst, "robot model: no object named '%s' in talos.xml", name);
    return id;
}

static int sensor_adr(cs_instance *inst, const mjModel *m, const char *name) {
    int id = find(inst, m, mjOBJ_SENSOR, name);
    return id < 0 ? -1 : m->sensor_adr[id];
}

static int create(cs_instance *inst) {
    if (!inst->resource_dir) {
        CS_LOG_ERROR(inst, "the robot needs its resources folder (talos/talos.xml), but the importer passed none");
        return 1;
    }
    char path[4096], error[1000] = "";
    snprintf(path, sizeof path, "%stalos/talos.xml", inst->resource_dir);
    mjSpec *spec = mj_parseXML(path, NULL, error, sizeof error);
    if (!spec) {
        CS_LOG_ERROR(inst, "cannot load the robot model %s: %s", path, error);
        return 1;
    }
    /* the plant draws nothing: without the visual geoms (and their meshes, 90 % of the compile time) the
     * model compiles in 30 ms instead of 300; collisions, inertias and sensors are the same, bit for bit */
    spec->compiler.discardvisual = 1;
    mjModel *m = mj_compile(spec, NULL);
    if (!m) {
        CS_LOG_ERROR(inst, "cannot compile the robot model %s: %s", path, mjs_getError(spec));
        mj_deleteSpec(spec);
        return 1;
    }
    mj_deleteSpec(spec);
    plant *s = calloc(1, sizeof *s);
    if (!s) {
        mj_deleteModel(m);
        return 1;
    }
    inst->kernel_mem = s;
    s->m = m;
    s->d = mj_makeData(m);
    if (!s->d) return 1;
    char name[128];
    int bad = 0;
    bad |= (s->base_body = find(inst, m, mjOBJ_BODY, "base_link")) < 0;
    bad |= (s->floor_geom = find(inst, m, mjOBJ_GEOM, "floor")) < 0;
    for (int k = 0; k < 2; k++) {
        snprintf(name, sizeof name, "%s_sole", SIDE[k]);
        bad |= (s->sole_site[k] = find(inst, m, mjOBJ_SITE, name)) < 0;
        snprintf(name, sizeof name, "%s_hand", SIDE[k]);
        bad |= (s->hand_site[k] = find(inst, m, mjOBJ_SITE, name)) < 0;
        snprintf(name, sizeof name, "%s_ankle_ft", SIDE[k]);
        bad |= (s->ankle_site[k] = find(inst, m, mjOBJ_SITE, name)) < 0;
        snprintf(name, sizeof name, "%s_wrist_ft", SIDE[k]);
        bad |= (s->wrist_site[k] = find(inst, m, mjOBJ_SITE, name)) < 0;
        snprintf(name, sizeof name, "wrist_%s_ft_tool_link", SIDE[k]);
        bad |= (s->tool_body[k] = find(inst, m, mjOBJ_BODY, name)) < 0;
        snprintf(name, sizeof name, "%s_ankle_force", SIDE[k]);
        bad |= (s->foot_force[k] = sensor_adr(inst, m, name)) < 0;
        snprintf(name, sizeof name, "%s_ankle_torque", SIDE[k]);
        bad |= (s->foot_torque[k] = sensor_adr(inst, m, name)) < 0;
        snprintf(name, sizeof name, "%s_wrist_force", SIDE[k]);
        bad |= (s->wrist_force[k] = sensor_adr(inst, m, name)) < 0;
        snprintf(name, sizeof name, "%s_wrist_torque", SIDE[k]);
        bad |= (s->wrist_torque[k] = sensor_adr(inst, m, name)) < 0;
        snprintf(name, sizeof name, "human_hand_%s", SIDE[k]);
        int body = find(inst, m, mjOBJ_BODY, name);
        bad |= body < 0 || (s->mocap[k] = m->body_mocapid[body]) < 0;
        snprintf(name, sizeof name, "human_hand_%s_weld", SIDE[k]);
        bad |= (s->weld[k] = find(inst, m, mjOBJ_EQUALITY, name)) < 0;
    }
    if (bad || m->nu != NJ || m->nq != 7 + NJ || m->nv != 6 + NJ) {
        CS_LOG_ERROR(inst, "robot model %s is not the Talos model this plant expects (%ld actuators, nq %ld)", path,
                     (long)m->nu, (long)m->nq);
        return 1;
    }
    s->gravity = -m->opt.gravity[2];
    s->state_size = mj_stateSize(m, mjSTATE_INTEGRATION);
    return 0;
}

static void destroy(cs_instance *inst) {
    plant *s = inst->kernel_mem;
    if (s->d) mj_deleteData(s->d);
    if (s->m) mj_deleteModel(s->m);
    free(s);
    inst->kernel_mem = NULL;
}

/* The tunable parameters and the inputs, written into MuJoCo before every physics step. */
static void apply_controls(cs_instance *inst, plant *s) {
    mjModel *m = s->m;
    mjData *d = s->d;
    const double *p = inst->p, *u = inst->u;
    int torque = p[CS_P_CONTROL_MODE] > 0.5;
    for (int k = 0; k < NJ; k++) {
        double *gain = m->actuator_gainprm + k * mjNGAIN, *bias = m->actuator_biasprm + k * mjNBIAS;
        if (torque) { /* a motor: force = ctrl */
            gain[0] = 1.0, bias[1] = 0.0, bias[2] = 0.0;
            d->ctrl[k] = u[CS_U_TAU + k];
        } else {      /* a position servo: force = kp (ctrl - q) - kv qdot */
            gain[0] = p[CS_P_KP + k], bias[1] = -p[CS_P_KP + k], bias[2] = -p[CS_P_KV + k];
            d->ctrl[k] = u[CS_U_Q_DES + k];
        }
    }
    for (int k = 0; k < 2; k++) {
        const double *target = u + (k == LEFT ? CS_U_HAND_TARGET_LEFT : CS_U_HAND_TARGET_RIGHT);
        memcpy(d->mocap_pos + 3 * s->mocap[k], target, 3 * sizeof(double));
        double quat[4] = {target[3], target[4], target[5], target[6]};
        mju_normalize4(quat);
        memcpy(d->mocap_quat + 4 * s->mocap[k], quat, 4 * sizeof(double));
        d->eq_active[s->weld[k]] = p[CS_P_HAND_COUPLING + k] > 0.5;
    }
    double *push = d->xfrc_applied + 6 * s->base_body;
    memcpy(push, u + CS_U_PUSH_FORCE, 3 * sizeof(double));
}

static int warning_count(const mjData *d) {
    return d->warning[mjWARN_BADQPOS].number + d->warning[mjWARN_BADQVEL].number +
           d->warning[mjWARN_BADQACC].number;
}

static void pose_of_site(const mjData *d, int site, double *pose) {
    memcpy(pose, d->site_xpos + 3 * site, 3 * sizeof(double));
    mju_mat2Quat(pose + 3, d->site_xmat + 9 * site);
}

/* A sensor's reading, the wrench the robot side applies to the body beyond the sensor, in the site
 * frame -> the wrench that body applies to the robot, world axes, about the site. */
static void site_wrench(const plant *s, int site, int force_adr, int torque_adr, double *w) {
    const double *R = s->d->site_xmat + 9 * site;
    double f[3], t[3];
    mju_mulMatVec3(f, R, s->d->sensordata + force_adr);
    mju_mulMatVec3(t, R, s->d->sensordata + torque_adr);
    for (int i = 0; i < 3; i++) w[i] = -f[i], w[3 + i] = -t[i];
}

static void compute_outputs(cs_instance *inst, plant *s) {
    const mjModel *m = s->m;
    const mjData *d = s->d;
    double *y = inst->y;
    const double *p = inst->p;
    /* base pose and twist: MuJoCo's free joint has the linear velocity in world axes and the angular
     * velocity in the body frame; the port is world axes for both */
    memcpy(y + CS_Y_BASE_POSE, d->qpos, 7 * sizeof(double));
    memcpy(y + CS_Y_BASE_TWIST, d->qvel, 3 * sizeof(double));
    mju_rotVecQuat(y + CS_Y_BASE_TWIST + 3, d->qvel + 3, d->qpos + 3);
    memcpy(y + CS_Y_Q, d->qpos + 7, NJ * sizeof(double));
    memcpy(y + CS_Y_V, d->qvel + 6, NJ * sizeof(double));
    memcpy(y + CS_Y_COM, d->subtree_com + 3 * s->base_body, 3 * sizeof(double));
    pose_of_site(d, s->hand_site[LEFT], y + CS_Y_LEFT_HAND_POSE);
    pose_of_site(d, s->hand_site[RIGHT], y + CS_Y_RIGHT_HAND_POSE);
    pose_of_site(d, s->sole_site[LEFT], y + CS_Y_LEFT_FOOT_POSE);
    pose_of_site(d, s->sole_site[RIGHT], y + CS_Y_RIGHT_FOOT_POSE);
    double *feet[2] = {y + CS_Y_LEFT_FOOT_WRENCH, y + CS_Y_RIGHT_FOOT_WRENCH};
    double *wrists[2] = {y + CS_Y_LEFT_WRIST_WRENCH, y + CS_Y_RIGHT_WRIST_WRENCH};
    double moment[3] = {0, 0, 0}, fz = 0.0;
    double g = -m->opt.gravity[2];
    for (int k = 0; k < 2; k++) {
        site_wrench(s, s->ankle_site[k], s->foot_force[k], s->foot_torque[k], feet[k]);
        /* the ZMP: the point of the ground (z = 0) about which the feet's moment has no x, y part */
        double r_x_f[3];
        mju_cross(r_x_f, d->site_xpos + 3 * s->ankle_site[k], feet[k]);
        for (int i = 0; i < 3; i++) moment[i] += feet[k][3 + i] + r_x_f[i];
        fz += feet[k][2];
        y[CS_Y_CONTACTS + k] = feet[k][2] > p[CS_P_CONTACT_THRESHOLD] ? 1.0 : 0.0;
        /* the wrists, compensated for the weight of the tool and gripper beyond the sensor, as a
         * calibrated force/torque sensor is: what remains is what the environment (the human) applies */
        site_wrench(s, s->wrist_site[k], s->wrist_force[k], s->wrist_torque[k], wrists[k]);
        double mass = m->body_mass[s->tool_body[k]], weight[3] = {0, 0, -mass * g}, arm[3], tau[3];
        for (int i = 0; i < 3; i++) arm[i] = d->xipos[3 * s->tool_body[k] + i] - d->site_xpos[3 * s->wrist_site[k] + i];
        mju_cross(tau, arm, weight);
        for (int i = 0; i < 3; i++) wrists[k][i] -= weight[i], wrists[k][3 + i] -= tau[i];
    }
    if (fz > p[CS_P_CONTACT_THRESHOLD]) {
        y[CS_Y_ZMP] = -moment[1] / fz;
        y[CS_Y_ZMP + 1] = moment[0] / fz;
    } else { /* no ground reaction: the ZMP is undefined; report the CoM's ground projection */
        y[CS_Y_ZMP] = y[CS_Y_COM];
        y[CS_Y_ZMP + 1] = y[CS_Y_COM + 1];
    }
    y[CS_Y_FALLEN] = d->qpos[2] < p[CS_P_FALLEN_HEIGHT] ? 1.0 : 0.0;
}

/* The model options the fixed parameters choose (time step, integrator, gravity, ground, control
 * limits): set by init, and again when an FMU state is loaded, so that a state restored into a fresh
 * instance (the orchestrator's initialization cache) runs the same model as the instance that made it. */
static void configure_model(cs_instance *inst, plant *s) {
    mjModel *m = s->m;
    const double *p = inst->p;
    m->opt.timestep = p[CS_P_TIMESTEP];
    m->opt.integrator = p[CS_P_INTEGRATOR] > 0.5 ? mjINT_RK4 : mjINT_IMPLICITFAST;
    for (int g = 0; g < m->ngeom; g++) m->geom_solref[2 * g] = p[CS_P_CONTACT_TIMECONST]; /* the contacts' stiffness */
    m->opt.gravity[0] = m->opt.gravity[1] = 0.0;
    m->opt.gravity[2] = p[CS_P_GRAVITY] > 0.5 ? -s->gravity : 0.0;
    int ground = p[CS_P_GROUND] > 0.5;
    m->geom_contype[s->floor_geom] = m->geom_conaffinity[s->floor_geom] = ground ? 1 : 0;
    int torque = p[CS_P_CONTROL_MODE] > 0.5;
    for (int k = 0; k < NJ; k++) { /* ctrl limits: joint range for servos, effort for motors */
        int joint = m->actuator_trnid[2 * k];
        double *range = m->actuator_ctrlrange + 2 * k;
        if (torque) memcpy(range, m->actuator_forcerange + 2 * k, 2 * sizeof(double));
        else memcpy(range, m->jnt_range + 2 * joint, 2 * sizeof(double));
    }
}

static int init(cs_instance *inst) {
    plant *s = inst->kernel_mem;
    mjModel *m = s->m;
    mjData *d = s->d;
    const double *p = inst->p;
    configure_model(inst, s);
    mj_resetData(m, d);
    d->qpos[0] = p[CS_P_BASE_XY], d->qpos[1] = p[CS_P_BASE_XY + 1], d->qpos[2] = 0.0;
    d->qpos[3] = 1.0, d->qpos[4] = d->qpos[5] = d->qpos[6] = 0.0;
    memcpy(d->qpos + 7, p + CS_P_Q0, NJ * sizeof(double));
    mj_kinematics(m, d);
    /* stand the lower sole on the ground (the sole frame is the bottom of the sole) */
    double lowest = fmin(d->site_xpos[3 * s->sole_site[LEFT] + 2], d->site_xpos[3 * s->sole_site[RIGHT] + 2]);
    d->qpos[2] = -lowest;
    apply_controls(inst, s);
    mj_forward(m, d);
    /* let the robot settle on its servos and the ground before the run starts, so that it starts from
     * rest (servo sag, contact penetration) instead of dropping into it at t = 0 */
    long settle = lround(p[CS_P_SETTLE_TIME] / m->opt.timestep);
    for (long i = 0; i < settle; i++) mj_step(m, d);
    mj_forward(m, d);
    s->warnings = warning_count(d);
    if (s->warnings) {
        CS_LOG_ERROR(inst, "MuJoCo found the robot unstable while it settled in its initial posture");
        return 1;
    }
    compute_outputs(inst, s);
    if (d->qpos[2] < p[CS_P_FALLEN_HEIGHT]) {
        CS_LOG_ERROR(inst, "the robot fell while it settled before the start time (base height %.3g m < "
                           "fallen_height %.3g m after %.3g s of settling): check its posture q0 and base_xy",
                     d->qpos[2], p[CS_P_FALLEN_HEIGHT], p[CS_P_SETTLE_TIME]);
        return 1;
    }
    return 0;
}

static int step(cs_instance *inst, double t, double h) {
    plant *s = inst->kernel_mem;
    double dt = s->m->opt.timestep;
    double steps = h / dt;
    if (!(steps <= CS_MAX_SUBSTEPS)) { /* before lround, which would overflow */
        CS_LOG_ERROR(inst, "a step of %.9g s needs %.3g physics steps of %.9g s (parameter 'timestep'), more "
                           "than the maximum of %.0f per doStep: take a smaller communication step", h, steps, dt,
                     CS_MAX_SUBSTEPS);
        return 1;
    }
    long n = lround(steps);
    if (n < 1 || fabs((double)n * dt - h) > 1e-9 * h) {
        CS_LOG_ERROR(inst, "the communication step %.9g s is not a whole number of physics steps of %.9g s "
                           "(parameter 'timestep')", h, dt);
        return 1;
    }
    apply_controls(inst, s);
    if (s->m->opt.integrator == mjINT_RK4) { /* RK4 cannot be split: whole steps, then the outputs' stages */
        for (long i = 0; i < n; i++) mj_step(s->m, s->d);
        mj_forward(s->m, s->d);
    } else {
        /* the sensors are read at the communication point only: the earlier physics steps skip them
         * (the last step's mj_step2 gives the force/torque readings, its mj_step1 the rest) */
        for (long i = 0; i < n; i++) {
            if (i + 1 < n) s->m->opt.disableflags |= mjDSBL_SENSOR;
            else s->m->opt.disableflags &= ~mjDSBL_SENSOR;
            mj_step2(s->m, s->d);
            mj_step1(s->m, s->d);
        }
    }
    int warnings = warning_count(s->d);
    if (warnings != s->warnings) {
        s->warnings = warnings;
        CS_LOG_ERROR(inst, "MuJoCo found the simulation unstable (a bad position, velocity or acceleration) "
                           "in the step from t = %.6g s; it reset the robot", t);
        return 1;
    }
    compute_outputs(inst, s);
    return 0;
}

static size_t extra_state_size(const cs_instance *inst) {
    return (size_t)((const plant *)inst->kernel_mem)->state_size;
}

static void save_extra(const cs_instance *inst, double *dst) {
    const plant *s = inst->kernel_mem;
    mj_getState(s->m, s->d, dst, mjSTATE_INTEGRATION);
}

/* the runtime has restored the parameters (inst->p) before it calls this */
static void load_extra(cs_instance *inst, const double *src) {
    plant *s = inst->kernel_mem;
    configure_model(inst, s);
    mj_setState(s->m, s->d, src, mjSTATE_INTEGRATION);
    /* the position and velocity stages at the restored state, as the next mj_step2 expects */
    if (s->m->opt.integrator == mjINT_RK4) mj_forward(s->m, s->d);
    else mj_step1(s->m, s->d);
    s->warnings = warning_count(s->d);
}

const cs_kernel cs_mujoco_plant = {
    .create = create,
    .destroy = destroy,
    .init = init,
    .step = step,
    .output = NULL, /* outputs are computed by init and step: none depends directly on an input */
    .extra_state_size = extra_state_size,
    .save_extra = save_extra,
    .load_extra = load_extra,
};
