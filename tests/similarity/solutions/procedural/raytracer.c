/* HW1 ray tracer, plain C style: global arrays, fscanf, one file. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXOBJ 4096
#define MAXV 65536

typedef struct { double x, y, z; } V3;
typedef struct { double amb[3], dif[3], spe[3], mir[3]; double phong; } Mat;
typedef struct { int c, m; double r; } Sph;
typedef struct { int a, b, c, m; } Tri;
typedef struct { V3 pos, inten; } Light;

static V3 verts[MAXV]; static int nverts;
static Mat mats[256]; static int nmats;
static Sph sphs[MAXOBJ]; static int nsph;
static Tri tris[MAXOBJ * 8]; static int ntri;
static Light lights[64]; static int nlights;
static V3 cam_pos, cam_gaze, cam_up, bg, ambient_light;
static double near_l, near_r, near_b, near_t, near_d, eps = 1e-3;
static int img_w, img_h, max_depth;

static V3 mk(double x, double y, double z) { V3 v; v.x = x; v.y = y; v.z = z; return v; }
static V3 add(V3 a, V3 b) { return mk(a.x + b.x, a.y + b.y, a.z + b.z); }
static V3 sub(V3 a, V3 b) { return mk(a.x - b.x, a.y - b.y, a.z - b.z); }
static V3 scl(V3 a, double s) { return mk(a.x * s, a.y * s, a.z * s); }
static double dt(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static V3 crs(V3 a, V3 b) { return mk(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
static V3 unit(V3 a) { double l = sqrt(dt(a, a)); return scl(a, 1.0 / l); }

static int read_tag(FILE *f, char *tag) { return fscanf(f, " %63s", tag) == 1; }

static void load(const char *path) {
    FILE *f = fopen(path, "r");
    char tag[64];
    if (!f) { fprintf(stderr, "cannot open %s\n", path); exit(1); }
    while (read_tag(f, tag)) {
        if (!strcmp(tag, "#BackgroundColor")) fscanf(f, "%lf %lf %lf", &bg.x, &bg.y, &bg.z);
        else if (!strcmp(tag, "#MaxRecursionDepth")) fscanf(f, "%d", &max_depth);
        else if (!strcmp(tag, "#ShadowRayEpsilon")) fscanf(f, "%lf", &eps);
        else if (!strcmp(tag, "#Camera")) {
            fscanf(f, "%lf %lf %lf %lf %lf %lf %lf %lf %lf", &cam_pos.x, &cam_pos.y, &cam_pos.z,
                   &cam_gaze.x, &cam_gaze.y, &cam_gaze.z, &cam_up.x, &cam_up.y, &cam_up.z);
            fscanf(f, "%lf %lf %lf %lf %lf %d %d", &near_l, &near_r, &near_b, &near_t, &near_d, &img_w, &img_h);
        } else if (!strcmp(tag, "#AmbientLight")) fscanf(f, "%lf %lf %lf", &ambient_light.x, &ambient_light.y, &ambient_light.z);
        else if (!strcmp(tag, "#PointLight")) {
            Light *l = &lights[nlights++]; int id;
            fscanf(f, "%d %lf %lf %lf %lf %lf %lf", &id, &l->pos.x, &l->pos.y, &l->pos.z, &l->inten.x, &l->inten.y, &l->inten.z);
        } else if (!strcmp(tag, "#Material")) {
            Mat *m = &mats[nmats++]; int id, i;
            fscanf(f, "%d", &id);
            for (i = 0; i < 3; i++) fscanf(f, "%lf", &m->amb[i]);
            for (i = 0; i < 3; i++) fscanf(f, "%lf", &m->dif[i]);
            for (i = 0; i < 3; i++) fscanf(f, "%lf", &m->spe[i]);
            for (i = 0; i < 3; i++) fscanf(f, "%lf", &m->mir[i]);
            fscanf(f, "%lf", &m->phong);
        } else if (!strcmp(tag, "#VertexList")) {
            while (fscanf(f, "%lf %lf %lf", &verts[nverts].x, &verts[nverts].y, &verts[nverts].z) == 3) nverts++;
        } else if (!strcmp(tag, "#Sphere")) {
            Sph *s = &sphs[nsph++]; int id;
            fscanf(f, "%d %d %d %lf", &id, &s->m, &s->c, &s->r);
        } else if (!strcmp(tag, "#Triangle")) {
            Tri *t = &tris[ntri++]; int id;
            fscanf(f, "%d %d %d %d %d", &id, &t->m, &t->a, &t->b, &t->c);
        }
    }
    fclose(f);
}

static double hit_sphere(V3 o, V3 d, const Sph *s) {
    V3 oc = sub(o, verts[s->c - 1]);
    double A = dt(d, d), B = 2 * dt(d, oc), C = dt(oc, oc) - s->r * s->r;
    double disc = B * B - 4 * A * C, t;
    if (disc < 0) return -1;
    t = (-B - sqrt(disc)) / (2 * A);
    if (t < 0) t = (-B + sqrt(disc)) / (2 * A);
    return t;
}

static double hit_triangle(V3 o, V3 d, const Tri *tr) {
    V3 a = verts[tr->a - 1], b = verts[tr->b - 1], c = verts[tr->c - 1];
    V3 e1 = sub(b, a), e2 = sub(c, a), p = crs(d, e2), q, s;
    double det = dt(e1, p), u, v;
    if (fabs(det) < 1e-12) return -1;
    s = sub(o, a); u = dt(s, p) / det;
    if (u < 0 || u > 1) return -1;
    q = crs(s, e1); v = dt(d, q) / det;
    if (v < 0 || u + v > 1) return -1;
    return dt(e2, q) / det;
}

static int nearest(V3 o, V3 d, double *tbest, V3 *normal, int *mat) {
    int i, found = 0; double t;
    *tbest = 1e30;
    for (i = 0; i < nsph; i++) {
        t = hit_sphere(o, d, &sphs[i]);
        if (t > 0 && t < *tbest) { *tbest = t; *mat = sphs[i].m - 1; found = 1;
            *normal = unit(sub(add(o, scl(d, t)), verts[sphs[i].c - 1])); }
    }
    for (i = 0; i < ntri; i++) {
        t = hit_triangle(o, d, &tris[i]);
        if (t > 0 && t < *tbest) { *tbest = t; *mat = tris[i].m - 1; found = 1;
            *normal = unit(crs(sub(verts[tris[i].b - 1], verts[tris[i].a - 1]), sub(verts[tris[i].c - 1], verts[tris[i].a - 1]))); }
    }
    return found;
}

static V3 radiance(V3 o, V3 d, int depth) {
    double t; V3 n, col, p; int m, i;
    if (!nearest(o, d, &t, &n, &m)) return depth == 0 ? bg : mk(0, 0, 0);
    p = add(o, scl(d, t));
    col = mk(mats[m].amb[0] * ambient_light.x, mats[m].amb[1] * ambient_light.y, mats[m].amb[2] * ambient_light.z);
    for (i = 0; i < nlights; i++) {
        V3 tl = sub(lights[i].pos, p), l = unit(tl), h, E, sn; double dist2 = dt(tl, tl), st, cosd, cosh;
        int sm;
        if (nearest(add(p, scl(n, eps)), l, &st, &sn, &sm) && st * st < dist2) continue;
        E = scl(lights[i].inten, 1.0 / dist2);
        cosd = dt(n, l); if (cosd < 0) cosd = 0;
        h = unit(sub(l, d)); cosh = dt(n, h); if (cosh < 0) cosh = 0;
        cosh = pow(cosh, mats[m].phong);
        col.x += (mats[m].dif[0] * cosd + mats[m].spe[0] * cosh) * E.x;
        col.y += (mats[m].dif[1] * cosd + mats[m].spe[1] * cosh) * E.y;
        col.z += (mats[m].dif[2] * cosd + mats[m].spe[2] * cosh) * E.z;
    }
    if (depth < max_depth && (mats[m].mir[0] > 0 || mats[m].mir[1] > 0 || mats[m].mir[2] > 0)) {
        V3 r = unit(sub(d, scl(n, 2 * dt(n, d)))), rc = radiance(add(p, scl(n, eps)), r, depth + 1);
        col.x += mats[m].mir[0] * rc.x; col.y += mats[m].mir[1] * rc.y; col.z += mats[m].mir[2] * rc.z;
    }
    return col;
}

static unsigned char clampc(double v) { return v > 255 ? 255 : (v < 0 ? 0 : (unsigned char)v); }

int main(int argc, char **argv) {
    V3 w, u, v, q; int x, y; FILE *out;
    if (argc < 2) { fprintf(stderr, "usage: %s scene.txt\n", argv[0]); return 1; }
    load(argv[1]);
    w = scl(unit(cam_gaze), -1); u = unit(crs(cam_up, w)); v = crs(w, u);
    q = add(add(cam_pos, scl(w, -near_d)), add(scl(u, near_l), scl(v, near_t)));
    out = fopen("output.ppm", "wb");
    fprintf(out, "P3\n%d %d\n255\n", img_w, img_h);
    for (y = 0; y < img_h; y++) {
        for (x = 0; x < img_w; x++) {
            double su = (x + 0.5) * (near_r - near_l) / img_w, sv = (y + 0.5) * (near_t - near_b) / img_h;
            V3 s = add(q, sub(scl(u, su), scl(v, sv)));
            V3 c = radiance(cam_pos, unit(sub(s, cam_pos)), 0);
            fprintf(out, "%d %d %d ", clampc(c.x), clampc(c.y), clampc(c.z));
        }
        fputc('\n', out);
    }
    fclose(out);
    return 0;
}
