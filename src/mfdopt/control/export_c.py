"""C sources of an exported control law: CasADi code generation, data header, harness.

Part of :mod:`mfdopt.control.export` (which re-exports these names):
:func:`generate_c` writes the law with :class:`casadi.CodeGenerator`,
:func:`data_header` its sizes, input roles and initial values (``%.17g``, so a
double round-trips), :func:`harness_source` a ``main`` reading one control
period per stdin line and printing the commands, keeping the law's state.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from mfdopt.control.export_inputs import LawInput, printed_outputs
from mfdopt.errors import InputError

__all__ = ["data_header", "generate_c", "harness_source"]


def generate_c(law: ca.Function, name: str) -> dict[str, str]:
    """C source and header of ``law`` under the C name ``name``: ``{filename: text}``."""
    if not name.isidentifier() or not name.isascii():
        raise InputError(f"C name {name!r}: use letters, digits and _ (not first a digit)")
    mx = [ca.MX.sym(law.name_in(i), law.sparsity_in(i)) for i in range(law.n_in())]
    f = ca.Function(
        name,
        mx,
        law.call(mx),
        [law.name_in(i) for i in range(law.n_in())],
        [law.name_out(j) for j in range(law.n_out())],
    )
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    cg.add(f)
    with tempfile.TemporaryDirectory(prefix="mfdopt-cg-") as tmp:
        cg.generate(tmp + "/")
        return {p.name: p.read_text() for p in sorted(Path(tmp).iterdir())}


def _c_array(values) -> str:
    v = np.asarray(values, float).ravel()
    if v.size == 0:
        return "{0.0}"
    return "{" + ", ".join(f"{x:.17g}" for x in v) + "}"


def data_header(name: str, law: ca.Function, inputs: list[LawInput], gain_loc) -> str:
    """``<name>_data.h``: sizes, roles and initial values for :func:`harness_source`."""
    roles = {"row": 0, "state": 1, "constant": 2}
    printed = printed_outputs(law, inputs)
    lines = [
        f"/* {name}_data.h: written by mfdopt control export; sizes and initial values */",
        f"#ifndef {name.upper()}_DATA_H",
        f"#define {name.upper()}_DATA_H",
        f"#define MFD_N_IN {law.n_in()}",
        f"#define MFD_N_OUT {law.n_out()}",
        f"#define MFD_GAIN_INPUT {gain_loc.input if gain_loc else -1}",
        f"#define MFD_GAIN_OFFSET {gain_loc.offset if gain_loc else 0}",
        f"#define MFD_GAIN_SIZE {gain_loc.size if gain_loc else 0}",
        "static const int mfd_in_size[MFD_N_IN] = {"
        + ", ".join(str(x.size) for x in inputs)
        + "};",
        "static const int mfd_in_role[MFD_N_IN] = {"
        + ", ".join(str(roles[x.role]) for x in inputs)
        + "}; /* 0 row, 1 state, 2 constant */",
        "static const int mfd_in_next[MFD_N_IN] = {"
        + ", ".join(str(-1 if x.next_output is None else x.next_output) for x in inputs)
        + "};",
        "static const char* mfd_in_name[MFD_N_IN] = {"
        + ", ".join(f'"{x.name}"' for x in inputs)
        + "};",
        "static const int mfd_out_size[MFD_N_OUT] = {"
        + ", ".join(str(int(law.numel_out(j))) for j in range(law.n_out()))
        + "};",
        "static const int mfd_out_print[MFD_N_OUT] = {"
        + ", ".join("1" if j in printed else "0" for j in range(law.n_out()))
        + "};",
        "static const char* mfd_out_name[MFD_N_OUT] = {"
        + ", ".join(f'"{law.name_out(j)}"' for j in range(law.n_out()))
        + "};",
    ]
    for i, x in enumerate(inputs):
        vals = x.initial if x.initial is not None else np.zeros(0)
        lines.append(f"static const double mfd_init_{i}[] = {_c_array(vals)};")
    lines.append(
        "static const double* mfd_init[MFD_N_IN] = {"
        + ", ".join(f"mfd_init_{i}" for i in range(len(inputs)))
        + "};"
    )
    lines.append("#endif")
    return "\n".join(lines) + "\n"


_HARNESS = r"""/* harness.c: written by mfdopt control export.
 *
 * One control period per line of stdin: the "row" inputs of the law, comma
 * separated, in the order given in README.md. Prints one line per period: the
 * law's outputs that do not feed its state (the commands first). Lines that do
 * not start with a number (a CSV header) are skipped. The state is kept between
 * lines. Options: --gains FILE replaces the gains (whitespace or comma separated).
 * Exit 2 on bad input, with one line on stderr.
 */
#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "@NAME@.h"
#include "@NAME@_data.h"

static int read_numbers(FILE* f, double* out, int n_max) {
  int n = 0;
  int c;
  char buf[64];
  int k = 0;
  while ((c = fgetc(f)) != EOF) {
    if (isspace(c) || c == ',') {
      if (k > 0) {
        buf[k] = 0;
        if (n >= n_max) return -1;
        out[n++] = strtod(buf, NULL);
        k = 0;
      }
    } else if (k < 63) {
      buf[k++] = (char)c;
    }
  }
  if (k > 0) {
    buf[k] = 0;
    if (n >= n_max) return -1;
    out[n++] = strtod(buf, NULL);
  }
  return n;
}

int main(int argc, char** argv) {
  const char* gains_file = NULL;
  int i, j;
  for (i = 1; i < argc; ++i) {
    if (strcmp(argv[i], "--gains") == 0 && i + 1 < argc) {
      gains_file = argv[++i];
    } else {
      fprintf(stderr, "usage: %s [--gains FILE] < rows.csv > outputs.csv; row inputs:", argv[0]);
      for (j = 0; j < MFD_N_IN; ++j) {
        if (mfd_in_role[j] == 0) fprintf(stderr, " %s (%d)", mfd_in_name[j], mfd_in_size[j]);
      }
      fprintf(stderr, "\n");
      return 2;
    }
  }
  double* in[MFD_N_IN];
  double* out[MFD_N_OUT];
  int n_row = 0;
  for (i = 0; i < MFD_N_IN; ++i) {
    in[i] = (double*)calloc(mfd_in_size[i] + 1, sizeof(double));
    if (mfd_in_role[i] != 0) {
      memcpy(in[i], mfd_init[i], mfd_in_size[i] * sizeof(double));
    } else {
      n_row += mfd_in_size[i];
    }
  }
  for (j = 0; j < MFD_N_OUT; ++j) out[j] = (double*)calloc(mfd_out_size[j] + 1, sizeof(double));
  if (gains_file != NULL) {
    if (MFD_GAIN_INPUT < 0) {
      fprintf(stderr, "--gains %s: this law has no gains\n", gains_file);
      return 2;
    }
    FILE* f = fopen(gains_file, "r");
    if (f == NULL) {
      fprintf(stderr, "--gains %s: cannot open the file\n", gains_file);
      return 2;
    }
    int n = read_numbers(f, in[MFD_GAIN_INPUT] + MFD_GAIN_OFFSET, MFD_GAIN_SIZE);
    fclose(f);
    if (n != MFD_GAIN_SIZE) {
      fprintf(stderr, "--gains %s: expected %d values, got %s%d\n", gains_file, MFD_GAIN_SIZE,
              n < 0 ? "more than " : "", n < 0 ? MFD_GAIN_SIZE : n);
      return 2;
    }
  }
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  if (@NAME@_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 2;
  const double** arg = (const double**)calloc(sz_arg + MFD_N_IN, sizeof(double*));
  double** res = (double**)calloc(sz_res + MFD_N_OUT, sizeof(double*));
  casadi_int* iw = (casadi_int*)calloc(sz_iw + 1, sizeof(casadi_int));
  double* w = (double*)calloc(sz_w + 1, sizeof(double));
  double* row = (double*)calloc(n_row + 1, sizeof(double));
  int first = 1;
  for (j = 0; j < MFD_N_OUT; ++j) {
    if (!mfd_out_print[j]) continue;
    for (i = 0; i < mfd_out_size[j]; ++i) {
      printf("%s%s_%d", first ? "" : ",", mfd_out_name[j], i + 1);
      first = 0;
    }
  }
  printf("\n");
  char line[1 << 16];
  long lineno = 0;
  while (fgets(line, sizeof line, stdin) != NULL) {
    ++lineno;
    char* p = line;
    while (*p == ' ' || *p == '\t') ++p;
    if (!(isdigit((unsigned char)*p) || *p == '-' || *p == '+' || *p == '.')) continue;
    int n = 0;
    while (*p != 0 && *p != '\n' && *p != '\r') {
      char* end;
      double v = strtod(p, &end);
      if (end == p) {
        fprintf(stderr, "stdin line %ld: not a number at \"%.20s\"\n", lineno, p);
        return 2;
      }
      if (n < n_row) row[n] = v;
      ++n;
      p = end;
      while (*p == ' ' || *p == '\t' || *p == ',') ++p;
    }
    if (n != n_row) {
      fprintf(stderr, "stdin line %ld: expected %d values, got %d (see README.md)\n", lineno,
              n_row, n);
      return 2;
    }
    int k = 0;
    for (i = 0; i < MFD_N_IN; ++i) {
      if (mfd_in_role[i] == 0) {
        memcpy(in[i], row + k, mfd_in_size[i] * sizeof(double));
        k += mfd_in_size[i];
      }
      arg[i] = in[i];
    }
    for (j = 0; j < MFD_N_OUT; ++j) res[j] = out[j];
    if (@NAME@(arg, res, iw, w, 0)) {
      fprintf(stderr, "stdin line %ld: the law failed\n", lineno);
      return 2;
    }
    first = 1;
    for (j = 0; j < MFD_N_OUT; ++j) {
      if (!mfd_out_print[j]) continue;
      for (i = 0; i < mfd_out_size[j]; ++i) {
        printf("%s%.17g", first ? "" : ",", out[j][i]);
        first = 0;
      }
    }
    printf("\n");
    for (i = 0; i < MFD_N_IN; ++i) {
      if (mfd_in_role[i] == 1) memcpy(in[i], out[mfd_in_next[i]], mfd_in_size[i] * sizeof(double));
    }
  }
  return 0;
}
"""


def harness_source(name: str) -> str:
    """``harness.c`` for the law ``name`` (reads ``<name>.h`` and ``<name>_data.h``)."""
    return _HARNESS.replace("@NAME@", name)
