/* bedarmor's lean granular contact for LAMMPS, loaded with `plugin load` (the PLUGIN package).

   pair_style bedarmor/granular [xplane|yplane|zplane lo hi] ... [carry WALLFIX ...]  (lo/hi may be NULL)
   pair_coeff * * E e nu x_gt mu law        law: mindlin/force (LAMMPS's) or history (LIGGGHTS's)

   One law for grain pairs and for the flat walls named in pair_style:
     normal      Hertz, k_n = 4/3 E* a delta with a = sqrt(R* delta) (`hertz/material E e nu`)
     damping     -damp sqrt(m* F_hertz / delta) v_n, damp from e (`damping coeff_restitution`)
     tangential  mindlin/force: the elastic tangential force is the contact's history,
                 dF = -8 G* a v_t dt, projected (magnitude kept) when the contact turns; spring +
                 dashpot x_gt damp sqrt(...) capped at mu |F_n| (`tangential mindlin/force NULL x_gt mu`);
                 history: LIGGGHTS's `tangential history`, the displacement is the history (xi +=
                 v_t dt, projected), F = -8 G* a xi; if the spring alone exceeds mu |F_n| the force is
                 the capped spring (xi reset to it, no dashpot), else spring + dashpot.
   Written from LAMMPS's documented `pair granular` model and LIGGGHTS's documented Hertz-Mindlin;
   no LAMMPS source is copied. Requires atom_style sphere, newton off and comm_modify vel yes.

   The contact history lives in fix BEDARMOR/HISTORY (created by the pair style): per atom, the tags
   of its touching partners with their 3 history values (stored on both atoms, negated on the
   second), and one 3-vector per wall plane. It travels with atoms between processors (exchange)
   and into restart files; the pair style keeps a copy per neighbour-list entry while it computes.
   A run restarted from pair granular + fix wall/gran with the same law keeps its histories: the
   restart's NEIGH_HISTORY entries, and those of the fix wall/gran ids named after `carry` (one per
   wall, in order), are taken over when the history fix is made (the first run after read_restart);
   the carried entries are then spent, as LAMMPS spends a fix's own.
*/

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "lammps.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

using namespace LAMMPS_NS;

namespace {

constexpr int MAXPARTNER = 48;  // touching partners one grain may hold
constexpr double EPSILON = 1e-10;
constexpr double FOURTHIRDS = 4.0 / 3.0;
constexpr double ROOTTHREEBYTWO = 1.22474487139158894067;    // sqrt(3/2)
constexpr double TWOROOTFIVEBYSIX = 1.82574185835055380345;  // 2 sqrt(5/6)
constexpr double PI = 3.14159265358979323846;
enum Law { MINDLIN_FORCE = 0, LIGGGHTS_HISTORY = 1 };

inline double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline double len3(const double *a) { return std::sqrt(dot3(a, a)); }
inline void cross3(const double *a, const double *b, double *c)
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

// The plugin interface of LAMMPS's PLUGIN package, as documented in "Writing plugins".
typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);
typedef struct {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;
} lammpsplugin_t;
typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);

}  // namespace

namespace LAMMPS_NS {

class PairBedarmorGranular;

/* The per-atom restart entries read_restart keeps for fixes not yet defined (protected in Modify;
   a pointer to member taken through a derived class reads them without UB). */
struct RestartEntries : Modify {
  static char **Modify::*ids() { return &RestartEntries::id_restart_peratom; }
  static char **Modify::*styles() { return &RestartEntries::style_restart_peratom; }
  static int *Modify::*indices() { return &RestartEntries::index_restart_peratom; }
  static int *Modify::*used() { return &RestartEntries::used_restart_peratom; }
  static int Modify::*count() { return &RestartEntries::nfix_restart_peratom; }
};

/* Per-atom contact history: partner tags and values, and the wall histories. */
class FixBedarmorHistory : public Fix {
 public:
  int nwall;
  int *npartner = nullptr;
  tagint **partner = nullptr;
  double **value = nullptr;
  double **wall = nullptr;
  PairBedarmorGranular *pair = nullptr;

  FixBedarmorHistory(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg < 4) error->all(FLERR, "Illegal fix BEDARMOR/HISTORY command: nwall [carried wall fix ids]");
    nwall = utils::inumeric(FLERR, arg[3], false, lmp);
    for (int k = 4; k < narg; k++) carry_walls.emplace_back(arg[k]);
    restart_peratom = 1;
    create_attribute = 1;
    maxexchange = 2 + 4 * MAXPARTNER + 3 * nwall;
    grow_arrays(atom->nmax);
    atom->add_callback(Atom::GROW);
    atom->add_callback(Atom::RESTART);
    for (int i = 0; i < atom->nmax; i++) set_arrays(i);
  }

  ~FixBedarmorHistory() override
  {
    atom->delete_callback(id, Atom::GROW);
    atom->delete_callback(id, Atom::RESTART);
    memory->destroy(npartner);
    memory->destroy(partner);
    memory->destroy(value);
    memory->destroy(wall);
  }

  int setmask() override { return FixConst::PRE_EXCHANGE | FixConst::MIN_PRE_EXCHANGE; }
  std::vector<std::string> carry_walls;  // ids of fix wall/gran whose restarted histories are the walls'
  void carry_from_pair_granular();
  void post_constructor() override { carry_from_pair_granular(); }
  void init() override;
  void setup_pre_exchange() override;
  void pre_exchange() override;
  void min_pre_exchange() override { pre_exchange(); }

  void add_partner(int i, tagint tag, const double *h, double sign)
  {
    int n = npartner[i];
    if (n == MAXPARTNER) error->one(FLERR, "fix BEDARMOR/HISTORY: a grain has more than {} contacts", MAXPARTNER);
    partner[i][n] = tag;
    double *v = &value[i][3 * n];
    v[0] = sign * h[0];
    v[1] = sign * h[1];
    v[2] = sign * h[2];
    npartner[i] = n + 1;
  }

  void grow_arrays(int nmax) override
  {
    memory->grow(npartner, nmax, "bedarmor/history:npartner");
    memory->grow(partner, nmax, MAXPARTNER, "bedarmor/history:partner");
    memory->grow(value, nmax, 3 * MAXPARTNER, "bedarmor/history:value");
    memory->grow(wall, nmax, 3 * (nwall > 0 ? nwall : 1), "bedarmor/history:wall");
  }

  void copy_arrays(int i, int j, int) override
  {
    npartner[j] = npartner[i];
    for (int k = 0; k < npartner[i]; k++) partner[j][k] = partner[i][k];
    for (int k = 0; k < 3 * npartner[i]; k++) value[j][k] = value[i][k];
    for (int k = 0; k < 3 * nwall; k++) wall[j][k] = wall[i][k];
  }

  void set_arrays(int i) override
  {
    npartner[i] = 0;
    for (int k = 0; k < 3 * nwall; k++) wall[i][k] = 0.0;
  }

  int pack_values(int i, double *buf)
  {
    int m = 0;
    buf[m++] = npartner[i];
    for (int k = 0; k < npartner[i]; k++) {
      buf[m++] = ubuf(partner[i][k]).d;
      for (int c = 0; c < 3; c++) buf[m++] = value[i][3 * k + c];
    }
    for (int k = 0; k < 3 * nwall; k++) buf[m++] = wall[i][k];
    return m;
  }

  int unpack_values(int i, const double *buf)
  {
    int m = 0;
    npartner[i] = static_cast<int>(buf[m++]);
    for (int k = 0; k < npartner[i]; k++) {
      partner[i][k] = (tagint) ubuf(buf[m++]).i;
      for (int c = 0; c < 3; c++) value[i][3 * k + c] = buf[m++];
    }
    for (int k = 0; k < 3 * nwall; k++) wall[i][k] = buf[m++];
    return m;
  }

  int pack_exchange(int i, double *buf) override;
  int unpack_exchange(int nlocal, double *buf) override { return unpack_values(nlocal, buf); }
  int pack_restart(int i, double *buf) override;
  void unpack_restart(int nlocal, int nth) override
  {
    double **extra = atom->extra;
    int m = 0;
    for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);
    unpack_values(nlocal, &extra[nlocal][m + 1]);
  }
  int size_restart(int i) override;
  int maxsize_restart() override { return 2 + 4 * MAXPARTNER + 3 * nwall; }
  double memory_usage() override
  {
    return (double) atom->nmax * (sizeof(int) + MAXPARTNER * (sizeof(tagint) + 3 * sizeof(double)) +
                                  3 * (nwall > 0 ? nwall : 1) * sizeof(double));
  }
};

/* The lean Hertz-Mindlin pair style with its walls. */
class PairBedarmorGranular : public Pair {
 public:
  bool slots_valid = false;  // the per-list-entry copy holds the current history
  bool slots_dirty = false;  // it changed since the per-atom lists were last written

  PairBedarmorGranular(LAMMPS *lmp) : Pair(lmp)
  {
    single_enable = 0;
    no_virial_fdotr_compute = 1;
    restartinfo = 0;
    finitecutflag = 1;
    comm_forward = 0;
  }

  ~PairBedarmorGranular() override
  {
    if (fix_history) {
      fix_history->pair = nullptr;
      if (modify->get_fix_by_id("BEDARMOR_HISTORY")) modify->delete_fix("BEDARMOR_HISTORY");
    }
    if (allocated) {
      memory->destroy(setflag);
      memory->destroy(cutsq);
    }
    memory->destroy(slot_start);
    memory->destroy(slot_touch);
    memory->destroy(slot_value);
    delete[] maxrad;
  }

  void settings(int narg, char **arg) override
  {
    nwall = 0;
    carry_walls.clear();
    int iarg = 0;
    while (iarg < narg) {
      std::string plane = arg[iarg];
      if (plane == "carry") {  // carry ID ...: the fix wall/gran ids whose restarted histories these walls take
        for (iarg++; iarg < narg; iarg++) carry_walls.emplace_back(arg[iarg]);
        break;
      }
      int dim = plane == "xplane" ? 0 : plane == "yplane" ? 1 : plane == "zplane" ? 2 : -1;
      if (dim < 0 || iarg + 3 > narg || nwall == 3)
        error->all(FLERR, "pair_style bedarmor/granular takes walls as: xplane|yplane|zplane lo hi");
      wall_dim[nwall] = dim;
      for (int side = 0; side < 2; side++) {
        std::string word = arg[iarg + 1 + side];
        wall_has[nwall][side] = word != "NULL";
        wall_at[nwall][side] = wall_has[nwall][side] ? utils::numeric(FLERR, word, false, lmp) : 0.0;
      }
      if (!wall_has[nwall][0] && !wall_has[nwall][1])
        error->all(FLERR, "pair_style bedarmor/granular: a wall plane needs lo or hi");
      nwall++;
      iarg += 3;
    }
  }

  void coeff(int narg, char **arg) override
  {
    if (narg != 8) error->all(FLERR, "pair_coeff for bedarmor/granular: I J E e nu x_gt mu law");
    if (!allocated) allocate();
    int ilo, ihi, jlo, jhi;
    utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
    utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
    youngs = utils::numeric(FLERR, arg[2], false, lmp);
    restitution = utils::numeric(FLERR, arg[3], false, lmp);
    poisson = utils::numeric(FLERR, arg[4], false, lmp);
    xt = utils::numeric(FLERR, arg[5], false, lmp);
    mu = utils::numeric(FLERR, arg[6], false, lmp);
    std::string name = arg[7];
    if (name == "mindlin/force") law = MINDLIN_FORCE;
    else if (name == "history") law = LIGGGHTS_HISTORY;
    else error->all(FLERR, "pair_coeff for bedarmor/granular: law is mindlin/force or history");
    if (youngs <= 0.0 || restitution <= 0.0 || restitution > 1.0 || poisson <= 0.0 || poisson >= 0.5 ||
        xt < 0.0 || mu < 0.0)
      error->all(FLERR, "pair_coeff for bedarmor/granular: needs E > 0, 0 < e <= 1, 0 < nu < 0.5, x_gt >= 0, mu >= 0");
    for (int i = ilo; i <= ihi; i++)
      for (int j = (jlo > i ? jlo : i); j <= jhi; j++) setflag[i][j] = 1;
    // LAMMPS's mixing of one material with itself, and with a flat wall of it
    double factor = (1 - poisson * poisson) / youngs;
    kn_pair = FOURTHIRDS * (1 / (factor + factor));
    double gfactor = 2 * (2 - poisson) * (1 + poisson) / youngs;
    kt_pair = 8.0 * (1 / (gfactor + gfactor));
    kn_wall = FOURTHIRDS * (youngs / (2 * (1 - poisson * poisson)));
    kt_wall = 8.0 * (youngs / (4.0 * (2 - poisson) * (1 + poisson)));
    double logcor = std::log(restitution);
    damp_coef = -ROOTTHREEBYTWO * TWOROOTFIVEBYSIX * logcor;
    damp_coef /= std::sqrt(PI * PI + logcor * logcor);
  }

  void init_style() override
  {
    if (!atom->radius_flag || !atom->rmass_flag || !atom->omega_flag || !atom->torque_flag)
      error->all(FLERR, "pair bedarmor/granular requires atom_style sphere");
    if (force->newton_pair) error->all(FLERR, "pair bedarmor/granular requires newton off");
    if (!comm->ghost_velocity) error->all(FLERR, "pair bedarmor/granular requires comm_modify vel yes");
    neighbor->add_request(this, NeighConst::REQ_SIZE);
    dt = update->dt;

    fix_history = dynamic_cast<FixBedarmorHistory *>(modify->get_fix_by_id("BEDARMOR_HISTORY"));
    if (!fix_history)
    {
      std::string command = "BEDARMOR_HISTORY all BEDARMOR/HISTORY " + std::to_string(nwall);
      for (auto &name : carry_walls) command += " " + name;
      fix_history = dynamic_cast<FixBedarmorHistory *>(modify->add_fix(command));
    }
    if (!fix_history || fix_history->nwall != nwall)
      error->all(FLERR, "pair bedarmor/granular: fix BEDARMOR_HISTORY does not match the walls");
    fix_history->pair = this;

    int ntypes = atom->ntypes;
    delete[] maxrad;
    maxrad = new double[ntypes + 1];
    double *mine = new double[ntypes + 1];
    for (int t = 0; t <= ntypes; t++) mine[t] = 0.0;
    for (int i = 0; i < atom->nlocal; i++)
      if (atom->radius[i] > mine[atom->type[i]]) mine[atom->type[i]] = atom->radius[i];
    MPI_Allreduce(mine, maxrad, ntypes + 1, MPI_DOUBLE, MPI_MAX, world);
    delete[] mine;
  }

  double init_one(int i, int j) override
  {
    if (setflag[i][j] == 0) error->all(FLERR, "pair bedarmor/granular: pair_coeff not set for all types");
    return maxrad[i] + maxrad[j];
  }

  /* Write the per-list-entry history back into the per-atom partner lists. */
  void unload_history()
  {
    if (!slots_valid || !list) return;
    int nlocal = atom->nlocal;
    tagint *tag = atom->tag;
    for (int i = 0; i < nlocal; i++) fix_history->npartner[i] = 0;
    for (int ii = 0; ii < list->inum; ii++) {
      int i = list->ilist[ii];
      int *jlist = list->firstneigh[i];
      for (int jj = 0; jj < list->numneigh[i]; jj++) {
        int s = slot_start[i] + jj;
        if (!slot_touch[s]) continue;
        int j = jlist[jj] & NEIGHMASK;
        fix_history->add_partner(i, tag[j], &slot_value[3 * s], 1.0);
        if (j < nlocal) fix_history->add_partner(j, tag[i], &slot_value[3 * s], -1.0);
      }
    }
    slots_dirty = false;
  }

  void invalidate_slots() { slots_valid = false; }

  void compute(int eflag, int vflag) override;

 private:
  double youngs = 0, restitution = 1, poisson = 0.3, xt = 0, mu = 0;
  int law = MINDLIN_FORCE;
  double kn_pair = 0, kt_pair = 0, kn_wall = 0, kt_wall = 0, damp_coef = 0, dt = 0;
  int nwall = 0, wall_dim[3] = {0, 0, 0}, wall_has[3][2] = {{0, 0}, {0, 0}, {0, 0}};
  double wall_at[3][2] = {{0, 0}, {0, 0}, {0, 0}};
  double *maxrad = nullptr;
  std::vector<std::string> carry_walls;
  FixBedarmorHistory *fix_history = nullptr;
  int *slot_start = nullptr;
  char *slot_touch = nullptr;
  double *slot_value = nullptr;
  int nstart_max = 0, nslot_max = 0;
  bigint loaded_at = -1;  // neighbor->lastcall of the list the slots belong to

  void allocate()
  {
    allocated = 1;
    int n = atom->ntypes + 1;
    memory->create(setflag, n, n, "pair:setflag");
    for (int i = 0; i < n; i++)
      for (int j = 0; j < n; j++) setflag[i][j] = 0;
    memory->create(cutsq, n, n, "pair:cutsq");
  }

  void load_history();
  void contact(double *dx, double radi, double radj, double meff, const double *vi, const double *vj,
               const double *omegai, const double *omegaj, double kn, double kt, double *h, int history_update,
               bool wall, double *force, double *torquei, double *torquej);
};

/* ---------------------------------------------------------------------- */

/* The block of restart entry `index` in atom i's restart values (each block starts with its size). */
static double *restart_block(double *values, int index)
{
  int m = 0;
  for (int k = 0; k < index; k++) m += static_cast<int>(values[m]);
  return &values[m];
}

static tagint tag_value(double stored)
{
  if (stored >= 1.0 && stored == std::floor(stored)) return (tagint) stored;  // stored as a number
  return (tagint) ubuf(stored).i;                                           // stored bitwise
}

/* A run restarted from `pair granular` + `fix wall/gran` (the same law, tangential mindlin/force):
   take their contact histories, so that a run can go on with this style with nothing lost. */
void FixBedarmorHistory::carry_from_pair_granular()
{
  int n = modify->*RestartEntries::count();
  char **ids = modify->*RestartEntries::ids(), **styles = modify->*RestartEntries::styles();
  int *indices = modify->*RestartEntries::indices(), *used = modify->*RestartEntries::used();
  int nlocal = atom->nlocal;
  for (int e = 0; e < n; e++) {
    std::string style = styles[e], fixid = ids[e];
    int wall_index = -1;
    for (int w = 0; w < (int) carry_walls.size(); w++)
      if (carry_walls[w] == fixid) wall_index = w;
    if (style == "NEIGH_HISTORY") {
      for (int i = 0; i < nlocal; i++) {
        double *block = restart_block(atom->extra[i], indices[e]);
        int size = static_cast<int>(block[0]), np = static_cast<int>(block[1]);
        if (np > 0 && size != 2 + 4 * np)
          error->one(FLERR, "fix BEDARMOR/HISTORY: the restart's pair granular history is not 3 values a contact "
                            "(another tangential law?); it cannot be carried");
        if (np > MAXPARTNER) error->one(FLERR, "fix BEDARMOR/HISTORY: a grain has more than {} contacts", MAXPARTNER);
        npartner[i] = np;
        for (int k = 0; k < np; k++) {
          partner[i][k] = tag_value(block[2 + 4 * k]);
          for (int c = 0; c < 3; c++) value[i][3 * k + c] = block[3 + 4 * k + c];
        }
      }
      used[e] = 1;
    } else if (style == "wall/gran" && wall_index >= 0 && wall_index < nwall) {
      for (int i = 0; i < nlocal; i++) {
        double *block = restart_block(atom->extra[i], indices[e]);
        if (static_cast<int>(block[0]) != 4)
          error->one(FLERR, "fix BEDARMOR/HISTORY: the restart's wall history is not 3 values; it cannot be carried");
        for (int c = 0; c < 3; c++) wall[i][3 * wall_index + c] = block[1 + c];
      }
      used[e] = 1;
    }
  }
}

void FixBedarmorHistory::init()
{
  if (pair) {
    pair->unload_history();
    pair->invalidate_slots();
  }
}

void FixBedarmorHistory::setup_pre_exchange() { init(); }

void FixBedarmorHistory::pre_exchange()
{
  if (pair) {
    if (pair->slots_dirty) pair->unload_history();
    pair->invalidate_slots();
  }
}

int FixBedarmorHistory::pack_exchange(int i, double *buf) { return pack_values(i, buf); }

int FixBedarmorHistory::pack_restart(int i, double *buf)
{
  if (pair && pair->slots_dirty) pair->unload_history();
  int m = pack_values(i, &buf[1]);
  buf[0] = m + 1;
  return m + 1;
}

int FixBedarmorHistory::size_restart(int i)
{
  if (pair && pair->slots_dirty) pair->unload_history();
  return 2 + 4 * npartner[i] + 3 * nwall;
}

/* Copy the per-atom partner lists into one history slot per neighbour-list entry. */
void PairBedarmorGranular::load_history()
{
  int nall = atom->nlocal + atom->nghost;
  if (nall > nstart_max) {
    nstart_max = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(slot_start);
    memory->create(slot_start, nstart_max, "pair:slot_start");
  }
  int total = 0;
  for (int ii = 0; ii < list->inum; ii++) {
    int i = list->ilist[ii];
    slot_start[i] = total;
    total += list->numneigh[i];
  }
  if (total > nslot_max) {
    nslot_max = total + total / 4 + 64;
    memory->destroy(slot_touch);
    memory->destroy(slot_value);
    memory->create(slot_touch, nslot_max, "pair:slot_touch");
    memory->create(slot_value, 3 * nslot_max, "pair:slot_value");
  }
  tagint *tag = atom->tag;
  for (int ii = 0; ii < list->inum; ii++) {
    int i = list->ilist[ii];
    int *jlist = list->firstneigh[i];
    int np = fix_history->npartner[i];
    tagint *partners = fix_history->partner[i];
    for (int jj = 0; jj < list->numneigh[i]; jj++) {
      int s = slot_start[i] + jj;
      tagint tj = tag[jlist[jj] & NEIGHMASK];
      slot_touch[s] = 0;
      double *h = &slot_value[3 * s];
      h[0] = h[1] = h[2] = 0.0;
      for (int k = 0; k < np; k++)
        if (partners[k] == tj) {
          const double *v = &fix_history->value[i][3 * k];
          h[0] = v[0];
          h[1] = v[1];
          h[2] = v[2];
          slot_touch[s] = 1;
          break;
        }
    }
  }
  slots_valid = true;
  loaded_at = neighbor->lastcall;
}

/* One contact, written as LAMMPS's granular model orders its operations (equal to round-off; the
   damping's m* F_hertz / delta is taken as m* k_n a). dx = x_i - x_j (or from the wall to the
   grain); h = its history; force, torques out. */
__attribute__((always_inline)) inline void PairBedarmorGranular::contact(
    double *dx, double radi, double radj, double meff, const double *vi, const double *vj, const double *omegai,
    const double *omegaj, double kn, double kt, double *h, int history_update, bool wall, double *force,
    double *torquei, double *torquej)
{
  double rsq = dot3(dx, dx);
  double radsum = wall ? radi : radi + radj;
  double reff = wall ? radi : radi * radj / radsum;
  double r = std::sqrt(rsq);
  double rinv = 1.0 / r;
  double delta = radsum - r;
  double dR = delta * reff;
  double nx[3] = {rinv * dx[0], rinv * dx[1], rinv * dx[2]};
  double vr[3] = {vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]};
  double vnnr = dot3(vr, nx);
  double vt[3] = {vr[0] - vnnr * nx[0], vr[1] - vnnr * nx[1], vr[2] - vnnr * nx[2]};
  double wr[3] = {radi * omegai[0] + radj * omegaj[0], radi * omegai[1] + radj * omegaj[1],
                  radi * omegai[2] + radj * omegaj[2]};
  double temp[3];
  cross3(wr, nx, temp);
  double vtr[3] = {vt[0] - temp[0], vt[1] - temp[1], vt[2] - temp[2]};

  double area = std::sqrt(dR);
  double knarea = kn * area;
  double fnormal = knarea * delta;
  double damp_prefactor = damp_coef * std::sqrt(meff * knarea);
  double fntot = fnormal + (-damp_prefactor * vnnr);
  double fscrit = std::fabs(fntot) * mu;
  double damp = xt * damp_prefactor;
  double k_scaled = kt * area;
  double fs[3];

  if (law == MINDLIN_FORCE) {
    if (history_update) {
      double rsht = dot3(h, nx);
      if (std::fabs(rsht) > EPSILON * fscrit) {  // the contact turned: project, keep the magnitude
        double shrsq = dot3(h, h);
        for (int c = 0; c < 3; c++) h[c] -= rsht * nx[c];
        double prjsq = dot3(h, h);
        double scale = prjsq > 0 ? std::sqrt(shrsq / prjsq) : 0;
        for (int c = 0; c < 3; c++) h[c] *= scale;
      }
      double step = -k_scaled * dt;
      for (int c = 0; c < 3; c++) h[c] += step * vtr[c];
    }
    for (int c = 0; c < 3; c++) fs[c] = -damp * vtr[c] + h[c];
    double fssq = dot3(fs, fs);
    if (fssq > fscrit * fscrit) {  // sliding: cap spring + dashpot at mu |F_n|
      if (dot3(h, h) != 0.0) {
        double ratio = fscrit / std::sqrt(fssq);
        for (int c = 0; c < 3; c++) {
          h[c] = ratio * fs[c] + damp * vtr[c];
          fs[c] *= ratio;
        }
      } else {
        fs[0] = fs[1] = fs[2] = 0.0;
      }
    }
  } else {
    if (history_update) {
      for (int c = 0; c < 3; c++) h[c] += dt * vtr[c];
      double rsht = dot3(h, nx);
      for (int c = 0; c < 3; c++) h[c] -= rsht * nx[c];
    }
    for (int c = 0; c < 3; c++) fs[c] = -(k_scaled * h[c]);
    double shrmag = len3(h);
    double spring = k_scaled * shrmag;
    if (spring > fscrit) {
      if (shrmag != 0.0) {
        double ratio = fscrit / spring;
        for (int c = 0; c < 3; c++) {
          fs[c] *= ratio;
          h[c] = -fs[c] / k_scaled;
        }
      } else {
        fs[0] = fs[1] = fs[2] = 0.0;
      }
    } else {
      for (int c = 0; c < 3; c++) fs[c] -= damp * vtr[c];
    }
  }

  for (int c = 0; c < 3; c++) force[c] = fntot * nx[c] + fs[c];
  cross3(nx, fs, torquei);
  for (int c = 0; c < 3; c++) torquei[c] = -torquei[c];
  if (wall) {
    for (int c = 0; c < 3; c++) torquei[c] *= radi;
  } else {
    double di = radi - 0.5 * delta, dj = radj - 0.5 * delta;
    for (int c = 0; c < 3; c++) {
      torquej[c] = torquei[c] * dj;
      torquei[c] *= di;
    }
  }
}

void PairBedarmorGranular::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  int history_update = update->setupflag ? 0 : 1;
  if (!slots_valid || neighbor->lastcall != loaded_at) load_history();

  double **x = atom->x, **v = atom->v, **f = atom->f, **omega = atom->omega, **torque = atom->torque;
  double *radius = atom->radius, *rmass = atom->rmass;
  int nlocal = atom->nlocal;
  int inum = list->inum, *ilist = list->ilist, *numneigh = list->numneigh, **firstneigh = list->firstneigh;
  double force[3], torquei[3], torquej[3], dx[3];
  static const double still[3] = {0.0, 0.0, 0.0};

  for (int ii = 0; ii < inum; ii++) {
    int i = ilist[ii];
    double xi = x[i][0], yi = x[i][1], zi = x[i][2], radi = radius[i], mi = rmass[i];
    double fi[3] = {0.0, 0.0, 0.0}, ti[3] = {0.0, 0.0, 0.0};
    int *jlist = firstneigh[i];
    int jnum = numneigh[i];
    int start = slot_start[i];
    for (int jj = 0; jj < jnum; jj++) {
      int j = jlist[jj] & NEIGHMASK;
      dx[0] = xi - x[j][0];
      dx[1] = yi - x[j][1];
      dx[2] = zi - x[j][2];
      double radj = radius[j];
      double radsum = radi + radj;
      int s = start + jj;
      double *h = &slot_value[3 * s];
      if (!(dot3(dx, dx) < radsum * radsum)) {
        if (slot_touch[s]) {
          slot_touch[s] = 0;
          h[0] = h[1] = h[2] = 0.0;
        }
        continue;
      }
      slot_touch[s] = 1;
      double mj = rmass[j];
      double meff = mi * mj / (mi + mj);
      contact(dx, radi, radj, meff, v[i], v[j], omega[i], omega[j], kn_pair, kt_pair, h, history_update, false,
              force, torquei, torquej);
      for (int c = 0; c < 3; c++) {
        fi[c] += force[c];
        ti[c] += torquei[c];
      }
      if (j < nlocal) {
        f[j][0] -= force[0];
        f[j][1] -= force[1];
        f[j][2] -= force[2];
        torque[j][0] += torquej[0];
        torque[j][1] += torquej[1];
        torque[j][2] += torquej[2];
      }
      if (evflag) ev_tally_xyz(i, j, nlocal, 0, 0.0, 0.0, force[0], force[1], force[2], dx[0], dx[1], dx[2]);
    }
    for (int c = 0; c < 3; c++) {
      f[i][c] += fi[c];
      torque[i][c] += ti[c];
    }
  }
  slots_dirty = true;

  // the flat walls: one history per plane (shared by its lo and hi sides, as fix wall/gran does)
  for (int w = 0; w < nwall; w++) {
    int d = wall_dim[w];
    for (int i = 0; i < nlocal; i++) {
      double del1 = wall_has[w][0] ? x[i][d] - wall_at[w][0] : 1e300;
      double del2 = wall_has[w][1] ? wall_at[w][1] - x[i][d] : 1e300;
      double gap = del1 < del2 ? del1 : -del2;
      double *h = &fix_history->wall[i][3 * w];
      double radi = radius[i];
      if (!(gap * gap < radi * radi)) {
        h[0] = h[1] = h[2] = 0.0;
        continue;
      }
      dx[0] = dx[1] = dx[2] = 0.0;
      dx[d] = gap;
      contact(dx, radi, 0.0, rmass[i], v[i], still, omega[i], still, kn_wall, kt_wall, h, history_update, true,
              force, torquei, torquej);
      f[i][0] += force[0];
      f[i][1] += force[1];
      f[i][2] += force[2];
      torque[i][0] += torquei[0];
      torque[i][1] += torquei[1];
      torque[i][2] += torquei[2];
    }
  }
}

}  // namespace LAMMPS_NS

/* ---------------------------------------------------------------------- */

static Pair *pair_creator(LAMMPS *lmp) { return new PairBedarmorGranular(lmp); }
static Fix *fix_creator(LAMMPS *lmp, int narg, char **arg) { return new FixBedarmorHistory(lmp, narg, arg); }

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_regfunc register_plugin = (lammpsplugin_regfunc) regfunc;
  lammpsplugin_t plugin;
  plugin.version = ((LAMMPS *) lmp)->version;
  plugin.style = "pair";
  plugin.name = "bedarmor/granular";
  plugin.info = "bedarmor's lean Hertz-Mindlin contact with walls";
  plugin.author = "bedarmor";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &pair_creator;
  plugin.handle = handle;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "BEDARMOR/HISTORY";
  plugin.info = "contact history of pair bedarmor/granular";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &fix_creator;
  (*register_plugin)(&plugin, lmp);
}
