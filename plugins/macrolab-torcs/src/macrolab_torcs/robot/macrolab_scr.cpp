/*
 * macrolab_scr: a TORCS 1.3.7 robot that speaks the SCR protocol over UDP, in strict lockstep.
 *
 * Copyright (C) 2026 the macrolab authors.
 *
 * This program is free software; you can redistribute it and/or modify it under the terms of
 * the GNU General Public License as published by the Free Software Foundation; either version 2
 * of the License, or (at your option) any later version. It links TORCS's own libraries
 * (robottools, tgf), which are GPL-2.0-or-later.
 *
 * What it does (docs/torcs.md has the protocol):
 *  - every decision tick (drive(), every 10 or 11 physics steps of 2 ms) it sends the car's
 *    state as an SCR sensor string, extended with SI fields ("(time t)" is TORCS's game clock),
 *    then WAITS for the client's action: the simulation never runs ahead of the client;
 *  - an action is the SCR action string "(accel a)(brake b)(steer s)[(gear g)(clutch c)]";
 *    without "(gear" the robot shifts itself and works the clutch (automatic gearbox, with
 *    the launch clutch of TORCS's bt robot);
 *  - "(meta 1)" (SCR) or "(restart)" restarts the race inside the process: the race is ended
 *    from here and the engine's race counter is reset so its state machine runs the race again
 *    (track stays loaded, car and robot are reloaded);
 *  - "(quit)" ends the race and lets TORCS exit;
 *  - "(track k)" answers with TORCS's track length, width and segment list from segment k
 *    (paged: "(next n)" says where the next page starts, -1 at the end);
 *  - SCR clients (snakeoil, gym_torcs) connect as usual: "SCR(init ...)" to the port in
 *    MACROLAB_TORCS_PORT (default 3001) gets "***identified***", and they receive the 19 track
 *    range sensors. macrolab's client instead gives its own port in MACROLAB_TORCS_CLIENT_PORT:
 *    the robot binds a free port and sends its first state there (no port can be taken twice).
 *
 * The module is linked with -z nodelete: TORCS unloads and reloads robots at every restart,
 * and the socket and client address must survive that. Strings handed to the engine are heap
 * copies (1.3.7 frees the module's name and description when it unloads a robot).
 */

#include <arpa/inet.h>
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <car.h>
#include <raceman.h>
#include <robot.h>
#include <robottools.h>
#include <tgf.h>
#include <track.h>

#define MODULE_NAME "macrolab_scr"
#define N_TRACK_SENSORS 19
#define SENSOR_RANGE 200.0
#define SHIFT 0.9
#define SHIFT_MARGIN 4.0
#define CLUTCH_SPEED 5.0
#define CLUTCH_FULL_MAX_TIME 2.0
#define PAGE_SEGMENTS 400

/* ---- state that survives the robot's unload/reload (the module is -z nodelete) ---------- */
static int g_sock = -1;
static struct sockaddr_in g_client;
static int g_have_client = 0;
static int g_scr_client = 0;       /* an SCR client (init string): send range sensors */
static double g_timeout_s = 600.0; /* no message for this long: the client is gone, exit */
static float g_angles[N_TRACK_SENSORS];
static double g_clutch_time = 0.0; /* the launch clutch's clock (automatic mode) */
static int g_ending = 0;           /* 1: restarting, 2: quitting (race ends at this tick) */
static tTrack *g_track = NULL;
static int g_binary = 0;          /* macrolab's binary wire (MACROLAB_TORCS_BINARY=1) */
static char g_out[65000];
static char g_in[65536];

/* macrolab's binary wire: the same lockstep, without formatting and parsing text. A state is
   BIN_STATE_MAGIC, the number of fields (uint32) and that many little-endian doubles in the
   order of BIN_FIELDS in process.py; an action is BIN_ACTION_MAGIC then steer, accel, brake
   (doubles). Commands ((restart), (track k), (state), (quit)) stay text. */
#define BIN_STATE_MAGIC "MLS1"
#define BIN_ACTION_MAGIC "MLA1"
#define BIN_ACTION_SIZE (8 + 3 * 8)
#define BIN_N_FIELDS 20

static tRmInfo *engine(void)
{
    tRmInfo **info = (tRmInfo **)dlsym(RTLD_DEFAULT, "ReInfo");
    return info ? *info : NULL;
}

static void die(const char *why)
{
    fprintf(stderr, "macrolab_scr: %s\n", why);
    fflush(stderr);
    _exit(3);
}

static void open_socket(void)
{
    if (g_sock >= 0) {
        return;
    }
    const char *timeout = getenv("MACROLAB_TORCS_TIMEOUT_S");
    if (timeout && *timeout) {
        g_timeout_s = atof(timeout);
    }
    /* die with the process that started us (it owns this simulator) */
    const char *parent = getenv("MACROLAB_TORCS_PARENT_PID");
    if (parent && *parent) {
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != (pid_t)atol(parent)) {
            die("the process that started TORCS is gone");
        }
    }
    g_sock = socket(AF_INET, SOCK_DGRAM, 0);
    if (g_sock < 0) {
        die("cannot create a UDP socket");
    }
    struct sockaddr_in addr;
    memset(&addr, 0, sizeof(addr));
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const char *client_port = getenv("MACROLAB_TORCS_CLIENT_PORT");
    if (client_port && *client_port) {
        addr.sin_port = 0; /* a free port, chosen by the kernel */
        memset(&g_client, 0, sizeof(g_client));
        g_client.sin_family = AF_INET;
        g_client.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        g_client.sin_port = htons((unsigned short)atoi(client_port));
        g_have_client = 1;
    } else {
        const char *port = getenv("MACROLAB_TORCS_PORT");
        addr.sin_addr.s_addr = htonl(INADDR_ANY);
        addr.sin_port = htons((unsigned short)(port && *port ? atoi(port) : 3001));
    }
    if (bind(g_sock, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        char why[128];
        snprintf(why, sizeof(why), "cannot bind UDP port %d: %s", ntohs(addr.sin_port),
                 strerror(errno));
        die(why);
    }
    for (int i = 0; i < N_TRACK_SENSORS; i++) {
        g_angles[i] = -90.0f + 10.0f * i;
    }
    const char *binary = getenv("MACROLAB_TORCS_BINARY");
    g_binary = g_have_client && binary && strcmp(binary, "1") == 0;
}

static void send_text(const char *text, size_t n)
{
    if (!g_have_client) {
        return;
    }
    sendto(g_sock, text, n, 0, (struct sockaddr *)&g_client, sizeof(g_client));
}

/* Wait for one datagram (NUL-terminated in g_in); exits TORCS when the client is gone. */
static int receive(void)
{
    struct pollfd p;
    p.fd = g_sock;
    p.events = POLLIN;
    int wait_ms = g_timeout_s > 0 ? (int)(g_timeout_s * 1000.0) : -1;
    for (;;) {
        int ready = poll(&p, 1, wait_ms);
        if (ready < 0 && errno == EINTR) {
            continue;
        }
        if (ready <= 0) {
            die("no message from the client: lockstep timeout, exiting");
        }
        struct sockaddr_in from;
        socklen_t len = sizeof(from);
        ssize_t n = recvfrom(g_sock, g_in, sizeof(g_in) - 1, 0, (struct sockaddr *)&from, &len);
        if (n < 0) {
            continue;
        }
        g_in[n] = '\0';
        if (!g_have_client || strncmp(g_in, "SCR", 3) == 0 || strstr(g_in, "(init") != NULL) {
            g_client = from;
            g_have_client = 1;
        }
        return (int)n;
    }
}

/* SCR clients repeat their init until they hear back; while TORCS was loading, several may
   have queued up. Answer one: each answer is a state, and lockstep allows one per action. */
static void drop_queued_inits(void)
{
    char peek[128];
    for (;;) {
        ssize_t n = recv(g_sock, peek, sizeof(peek) - 1, MSG_PEEK | MSG_DONTWAIT);
        if (n <= 0) {
            return;
        }
        peek[n] = '\0';
        if (strncmp(peek, "SCR", 3) != 0 && strstr(peek, "(init") == NULL) {
            return;
        }
        recv(g_sock, g_in, sizeof(g_in) - 1, MSG_DONTWAIT);
    }
}

static int field(const char *text, const char *name, double *value)
{
    const char *at = strstr(text, name);
    if (!at) {
        return 0;
    }
    char *end;
    double v = strtod(at + strlen(name), &end);
    if (end == at + strlen(name)) {
        return 0;
    }
    *value = v;
    return 1;
}

/* ---- the SCR sensors ------------------------------------------------------------------- */

static double track_range(tCarElt *car, double angle_rad)
{
    /* distance from the car to the track edge along a ray, by stepping then bisecting */
    double heading = car->_yaw + angle_rad;
    double dx = cos(heading), dy = sin(heading);
    tTrkLocPos pos;
    double inside = 0.0, outside = -1.0;
    for (double d = 2.0; d <= SENSOR_RANGE; d += 2.0) {
        RtTrackGlobal2Local(car->_trkPos.seg, car->_pos_X + d * dx, car->_pos_Y + d * dy, &pos,
                            TR_LPOS_MAIN);
        if (pos.toRight < 0 || pos.toLeft < 0) {
            outside = d;
            break;
        }
        inside = d;
    }
    if (outside < 0) {
        return SENSOR_RANGE;
    }
    for (int i = 0; i < 8; i++) {
        double mid = 0.5 * (inside + outside);
        RtTrackGlobal2Local(car->_trkPos.seg, car->_pos_X + mid * dx, car->_pos_Y + mid * dy,
                            &pos, TR_LPOS_MAIN);
        if (pos.toRight < 0 || pos.toLeft < 0) {
            outside = mid;
        } else {
            inside = mid;
        }
    }
    return inside;
}

static size_t state_text(tCarElt *car, tSituation *s)
{
    char *o = g_out;
    size_t left = sizeof(g_out);
    int n;
#define PUT(...)                                  \
    do {                                          \
        n = snprintf(o, left, __VA_ARGS__);       \
        if (n < 0 || (size_t)n >= left) {         \
            return sizeof(g_out) - left;          \
        }                                         \
        o += n;                                   \
        left -= n;                                \
    } while (0)

    tdble track_angle = RtTrackSideTgAngleL(&car->_trkPos);
    double yaw_error = car->_yaw - track_angle; /* + : the car points left of the track axis */
    NORM_PI_PI(yaw_error);
    double width = car->_trkPos.seg->width;
    double wheel = 0.5 * (car->priv.wheel[0].relPos.az + car->priv.wheel[1].relPos.az);

    /* standard SCR fields (km/h for the speeds, as the SCR manual defines them) */
    PUT("(angle %.7g)(curLapTime %.7g)(damage %d)(distFromStart %.9g)(distRaced %.9g)",
        -yaw_error, car->_curLapTime, car->_dammage, car->_distFromStartLine, car->_distRaced);
    PUT("(focus -1 -1 -1 -1 -1)(fuel %.7g)(gear %d)(lastLapTime %.7g)(opponents", car->_fuel,
        car->_gear, car->_lastLapTime);
    for (int i = 0; i < 36; i++) {
        PUT(" 200");
    }
    PUT(")(racePos %d)(rpm %.7g)(speedX %.7g)(speedY %.7g)(speedZ %.7g)(track", car->_pos,
        car->_enginerpm * 30.0 / M_PI, car->_speed_x * 3.6, car->_speed_y * 3.6,
        car->_speed_z * 3.6);
    for (int i = 0; i < N_TRACK_SENSORS; i++) {
        double range = -1.0;
        if (g_scr_client && fabs(car->_trkPos.toMiddle) <= 0.5 * width) {
            range = track_range(car, g_angles[i] * M_PI / 180.0);
        }
        PUT(" %.5g", range);
    }
    PUT(")(trackPos %.7g)(wheelSpinVel %.7g %.7g %.7g %.7g)(z %.7g)",
        car->_trkPos.toMiddle / (0.5 * width), car->_wheelSpinVel(0), car->_wheelSpinVel(1),
        car->_wheelSpinVel(2), car->_wheelSpinVel(3), car->_pos_Z - RtTrackHeightL(&car->_trkPos));
    /* macrolab's extension: SI units, game time, the pose */
    PUT("(time %.9g)(laps %d)(x %.9g)(y %.9g)(yaw %.9g)(vx %.9g)(vy %.9g)(yawRate %.9g)",
        s->currentTime, car->_laps, car->_pos_X, car->_pos_Y, car->_yaw, car->_speed_x,
        car->_speed_y, car->_yaw_rate);
    PUT("(toMiddle %.9g)(yawError %.9g)(width %.7g)(wheelAngle %.7g)(steerLock %.7g)(segment %d)",
        car->_trkPos.toMiddle, yaw_error, width, wheel, car->_steerLock, car->_trkPos.seg->id);
#undef PUT
    return sizeof(g_out) - left;
}

/* The state on the binary wire: the fields macrolab reads, as doubles (BIN_FIELDS). */
static size_t state_binary(tCarElt *car, tSituation *s)
{
    tdble track_angle = RtTrackSideTgAngleL(&car->_trkPos);
    double yaw_error = car->_yaw - track_angle;
    NORM_PI_PI(yaw_error);
    double width = car->_trkPos.seg->width;
    double wheel = 0.5 * (car->priv.wheel[0].relPos.az + car->priv.wheel[1].relPos.az);
    double v[BIN_N_FIELDS] = {
        s->currentTime, car->_distFromStartLine, car->_trkPos.toMiddle, yaw_error,
        car->_speed_x, car->_speed_y, car->_yaw_rate, wheel, width, car->_pos_X, car->_pos_Y,
        (double)car->_laps, car->_lastLapTime, (double)car->_gear, car->_yaw,
        car->_curLapTime, car->_distRaced, car->_enginerpm * 30.0 / M_PI, car->_steerLock,
        (double)car->_trkPos.seg->id,
    };
    unsigned int count = BIN_N_FIELDS;
    memcpy(g_out, BIN_STATE_MAGIC, 4);
    memcpy(g_out + 4, &count, 4);
    memcpy(g_out + 8, v, sizeof(v));
    return 8 + sizeof(v);
}

static size_t state_message(tCarElt *car, tSituation *s)
{
    return g_binary ? state_binary(car, s) : state_text(car, s);
}

static size_t track_text(int from)
{
    char *o = g_out;
    size_t left = sizeof(g_out);
    int n;
    tTrack *t = g_track;
    n = snprintf(o, left, "(trackLength %.9g)(trackWidth %.7g)(nsegs %d)(from %d)", t->length,
                 t->width, t->nseg, from);
    o += n;
    left -= n;
    tTrackSeg *seg = t->seg->next; /* t->seg is the last segment; its next is the first */
    for (int i = 0; i < from && i < t->nseg; i++) {
        seg = seg->next;
    }
    int i = from;
    for (; i < t->nseg && i < from + PAGE_SEGMENTS; i++, seg = seg->next) {
        const char *type = seg->type == TR_STR ? "str" : (seg->type == TR_LFT ? "lft" : "rgt");
        n = snprintf(o, left, "(seg %d %s %.9g %.9g %.9g %.9g %.7g %s)", seg->id, type,
                     seg->lgfromstart, seg->length, seg->type == TR_STR ? 0.0 : seg->radius,
                     seg->type == TR_STR ? 0.0 : seg->arc, seg->width,
                     seg->name ? seg->name : "-");
        if (n < 0 || (size_t)n >= left) {
            break;
        }
        o += n;
        left -= n;
    }
    n = snprintf(o, left, "(next %d)", i < t->nseg ? i : -1);
    if (n > 0 && (size_t)n < left) {
        left -= n;
    }
    return sizeof(g_out) - left;
}

/* ---- driving --------------------------------------------------------------------------- */

static int automatic_gear(tCarElt *car)
{
    if (car->_gear <= 0) {
        return 1;
    }
    float ratio_up = car->_gearRatio[car->_gear + car->_gearOffset];
    float omega = car->_enginerpmRedLine / ratio_up;
    float radius = car->_wheelRadius(2);
    if (car->_gear < car->_gearNb - 1 - car->_gearOffset && omega * radius * SHIFT < car->_speed_x) {
        return car->_gear + 1;
    }
    if (car->_gear > 1) {
        float ratio_down = car->_gearRatio[car->_gear + car->_gearOffset - 1];
        omega = car->_enginerpmRedLine / ratio_down;
        if (omega * radius * SHIFT > car->_speed_x + SHIFT_MARGIN) {
            return car->_gear - 1;
        }
    }
    return car->_gear;
}

/* The launch clutch of TORCS's bt robot: slipped in first gear so the engine stays near half
   its red line while the car gets going, engaged fully within 2 s; out in the higher gears. */
static double automatic_clutch(tCarElt *car, int gear)
{
    if (gear > 1) {
        g_clutch_time = 0.0;
        return 0.0;
    }
    double drpm = car->_enginerpm - car->_enginerpmRedLine / 2.0;
    g_clutch_time = fmin(CLUTCH_FULL_MAX_TIME, g_clutch_time);
    double clutch_t = (CLUTCH_FULL_MAX_TIME - g_clutch_time) / CLUTCH_FULL_MAX_TIME;
    if (gear == 1 && car->_accelCmd > 0.0) {
        g_clutch_time += RCM_MAX_DT_ROBOTS;
    }
    if (drpm <= 0) {
        return clutch_t;
    }
    if (gear != 1) {
        g_clutch_time = 0.0;
        return 0.0;
    }
    double omega = car->_enginerpmRedLine / car->_gearRatio[gear + car->_gearOffset];
    double radius = car->_wheelRadius(2);
    double speed_ratio = (CLUTCH_SPEED + fmax(0.0, car->_speed_x)) / fabs(radius * omega);
    double clutch_r = fmax(0.0, 1.0 - speed_ratio * 2.0 * drpm / car->_enginerpmRedLine);
    return fmin(clutch_t, clutch_r);
}

static void end_race(tSituation *s, int quit)
{
    tRmInfo *re = engine();
    if (!re) {
        die("cannot find the race engine (ReInfo)");
    }
    /* Restart: the race counter back to 1, so RePostRace runs race 2 of the two identical
       races again instead of ending the event. Quit: the counter at the last race. */
    int races = GfParmGetEltNb(re->params, RM_SECT_RACES);
    GfParmSetNum(re->results, RE_SECT_CURRENT, RE_ATTR_CUR_RACE, NULL,
                 quit ? (tdble)races : 1.0f);
    s->_raceState = RM_RACE_ENDED;
    re->_reCurTime += 10.0; /* leave ReUpdate's 2 s console loop after this step */
    g_ending = quit ? 2 : 1;
}

static void hold(tCarElt *car)
{
    car->_accelCmd = 0.0f;
    car->_brakeCmd = 1.0f;
    car->_steerCmd = 0.0f;
    car->_clutchCmd = 0.0f;
    car->_gearCmd = 0;
}

static void drive(int index, tCarElt *car, tSituation *s)
{
    (void)index;
    memset((void *)&car->ctrl, 0, sizeof(tCarCtrl));
    if (g_ending || s->currentTime < 0 || (s->_raceState & RM_RACE_PRESTART)) {
        hold(car);
        return;
    }
    size_t n = state_message(car, s);
    send_text(g_out, n);
    for (;;) {
        int got = receive();
        if (got == BIN_ACTION_SIZE && memcmp(g_in, BIN_ACTION_MAGIC, 4) == 0) {
            double a[3];
            memcpy(a, g_in + 8, sizeof(a));
            car->_steerCmd = (float)fmin(fmax(a[0], -1.0), 1.0);
            car->_accelCmd = (float)fmin(fmax(a[1], 0.0), 1.0);
            car->_brakeCmd = (float)fmin(fmax(a[2], 0.0), 1.0);
            car->_gearCmd = automatic_gear(car);
            car->_clutchCmd = (float)automatic_clutch(car, car->_gearCmd);
            return;
        }
        if (strncmp(g_in, "SCR", 3) == 0 || strstr(g_in, "(init") != NULL) {
            g_scr_client = 1;
            g_binary = 0; /* an SCR client reads text */
            drop_queued_inits();
            send_text("***identified***", 16);
            n = state_text(car, s);
            send_text(g_out, n);
            continue;
        }
        if (strncmp(g_in, "(track", 6) == 0) {
            double from = 0;
            field(g_in, "(track", &from);
            n = track_text((int)from);
            send_text(g_out, n);
            continue;
        }
        if (strncmp(g_in, "(state", 6) == 0) {
            n = state_message(car, s);
            send_text(g_out, n);
            continue;
        }
        double meta = 0;
        field(g_in, "(meta", &meta);
        if (strncmp(g_in, "(restart", 8) == 0 || meta == 1) {
            hold(car);
            end_race(s, 0);
            return;
        }
        if (strncmp(g_in, "(quit", 5) == 0 || meta == 2) {
            hold(car);
            end_race(s, 1);
            return;
        }
        double accel = 0, brake = 0, steer = 0, clutch = 0, gear = 0;
        field(g_in, "(accel", &accel);
        field(g_in, "(brake", &brake);
        field(g_in, "(steer", &steer);
        field(g_in, "(clutch", &clutch);
        car->_accelCmd = (float)fmin(fmax(accel, 0.0), 1.0);
        car->_brakeCmd = (float)fmin(fmax(brake, 0.0), 1.0);
        car->_steerCmd = (float)fmin(fmax(steer, -1.0), 1.0);
        if (field(g_in, "(gear", &gear)) { /* an SCR client drives its own gearbox */
            car->_gearCmd = (int)gear;
            car->_clutchCmd = (float)fmin(fmax(clutch, 0.0), 1.0);
        } else { /* automatic: the robot shifts and works the clutch */
            car->_gearCmd = automatic_gear(car);
            car->_clutchCmd = (float)automatic_clutch(car, car->_gearCmd);
        }
        return;
    }
}

/* ---- the robot interface --------------------------------------------------------------- */

static void init_track(int index, tTrack *track, void *car_handle, void **car_parm_handle,
                       tSituation *s)
{
    (void)index;
    (void)car_handle;
    (void)s;
    g_track = track;
    *car_parm_handle = NULL; /* the car's default setup */
}

static void new_race(int index, tCarElt *car, tSituation *s)
{
    (void)index;
    (void)car;
    (void)s;
    g_ending = 0;
    g_clutch_time = 0.0;
}

static void end_of_race(int index, tCarElt *car, tSituation *s)
{
    (void)index;
    (void)car;
    (void)s;
}

static int pit_command(int index, tCarElt *car, tSituation *s)
{
    (void)index;
    (void)car;
    (void)s;
    return ROB_PIT_IM;
}

static void shutdown(int index)
{
    (void)index;
    if (g_ending == 2) {
        /* quitting: tell the client the simulator is going (SCR's word for it) */
        send_text("***shutdown***", 14);
    }
}

static int init_interface(int index, void *pt)
{
    tRobotItf *itf = (tRobotItf *)pt;
    itf->rbNewTrack = init_track;
    itf->rbNewRace = new_race;
    itf->rbDrive = drive;
    itf->rbPitCmd = pit_command;
    itf->rbEndRace = end_of_race;
    itf->rbShutdown = shutdown;
    itf->index = index;
    return 0;
}

extern "C" int macrolab_scr(tModInfo *modInfo)
{
    open_socket();
    memset(modInfo, 0, 10 * sizeof(tModInfo));
    modInfo[0].name = strdup(MODULE_NAME); /* heap copies: the engine frees them */
    modInfo[0].desc = strdup("SCR protocol over UDP in strict lockstep (macrolab)");
    modInfo[0].fctInit = init_interface;
    modInfo[0].gfId = ROB_IDENT;
    modInfo[0].index = 0;
    return 0;
}
