"""Formulas of the report: matplotlib mathtext rendered to SVG (weasyprint shows SVG, not MathML), one file
per formula beside the report (``formulas/<key>.svg``), shown by an ``<img>`` like the figures."""

from __future__ import annotations

import functools
import hashlib
import io
import os
import re
from pathlib import Path

import matplotlib as mpl
from matplotlib import mathtext

from report import svgslim

_PROLOGUE = re.compile(r"^.*?(?=<svg)", re.S)
_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.S)
_SIZE = re.compile(r'(<svg[^>]*?)\swidth="([\d.]+)pt"\s+height="([\d.]+)pt"')

FORMULAS: dict[str, str] = {
    # the iCAT method (Simetti & Casalino 2016), one priority level k
    "icat_X": r"$X_k = J_k Q_{k-1},\quad W_k = X_k X_k^{\#,A_k,Q_{k-1}},\quad "
    r"Q_k = Q_{k-1}\,(I - X_k^{\#,A_k,I} X_k)$",
    "icat_rho": r"$\rho_k = (I - Q_{k-1} X_k^{\#,A_k,I} W_k J_k)\,\rho_{k-1} + Q_{k-1}"
    r" X_k^{\#,A_k,I} W_k\,\dot{\bar{x}}_k,"
    r"\quad \rho_0 = 0,\ Q_0 = I,\ \dot{y} = \rho_{\mathrm{last}}$",
    "icat_pinv": r"$X^{\#,A,Q} = \mathrm{RegPinv}\left(X^T A X + \eta\,(I-Q)^T (I-Q)\right) X^T A A$",
    "reg_pinv": r"$\mathrm{RegPinv}(M) = V\,\mathrm{diag}\left(\frac{s_i}{s_i^2 + p_i}\right) U^T,\quad "
    r"p_i = \lambda\,\frac{1 + \cos(\pi s_i / s_{th})}{2}\ \mathrm{if}\ s_i < s_{th},\ \mathrm{else}\ 0$",
    "bells": r"$B^{\uparrow}(x; a, b) = \frac{1 - \cos(\pi s)}{2},\quad B^{\downarrow}(x; a, b) = "
    r"\frac{1 + \cos(\pi s)}{2},\quad s = \mathrm{clamp}\left(\frac{x - a}{b - a}, 0, 1\right)$",
    "transition": r"$a_k(t) = a_k^{\mathrm{int}}\ a_k^{\mathrm{ext}}(t),\quad a^{\mathrm{ext}} = "
    r"B^{\uparrow}(t; t_0, t_0 + T)\ \mathrm{entering},\ B^{\downarrow}(t; t_0, t_0 + T)\ \mathrm{leaving}$",
    # mission 2 tasks (command ydot = [qdot_L; qdot_R], 14)
    "jl_jacobian": r"$J_{jl,i} = e_i^T \in \mathbb{R}^{1 \times 14}$ (joint space: no projection)",
    "jl_activation": r"$a_{jl,i} = B^{\uparrow}(q_i; q_{\max,i} - \delta, q_{\max,i}) + "
    r"B^{\downarrow}(q_i; q_{\min,i}, q_{\min,i} + \delta)$",
    "jl_reference": r"$\dot{\bar{x}}_{jl,i} = \mathrm{sat}_{\dot{q}_{jl}}\left(\gamma_{jl}\,(q_{s,i}"
    r" - q_i)\right),\quad "
    r"q_{s,i} = q_{\max,i} - \delta - \beta\ \mathrm{if}\ q_i > \frac{q_{\max,i} +"
    r" q_{\min,i}}{2},\ \mathrm{else}\ q_{\min,i} + \delta + \beta$",
    "ma_jacobian": r"$J_{ma} = e_z^T\,J_{v,WT} \in \mathbb{R}^{1 \times n}$ (linear z row of the"
    r" tool Jacobian, in W)",
    "ma_reference": r"$a_{ma} = B^{\downarrow}(h; h_{\min}, h_{\min} + \delta_h),\quad "
    r"\dot{\bar{x}}_{ma} = \mathrm{sat}\left(\gamma_{ma}\,(h_{\min} + \delta_h + \beta_h - h)\right)$",
    "tool_jacobian": r"$J_{t} = J_{WT} = \left[\substack{J_{\omega,WT} \\ J_{v,WT}}\right] \in"
    r" \mathbb{R}^{6 \times 14}$"
    r" (tool frame twist $[\omega; v]$, projected in W)",
    "tool_reference": r"$\dot{\bar{x}}_{t} = \left[\mathrm{sat}_{\omega}(\gamma\,\theta\,k)"
    r" ;\ \mathrm{sat}_{v}(\gamma\,(p_{WG} - p_{WT}))\right],"
    r"\quad \theta k = \log(R_{WG} R_{WT}^T)$",
    "rigid_jacobian": r"$J_{rg} = \left[J_{WO}^{L},\ -J_{WO}^{R}\right] \in \mathbb{R}^{6 \times 14},\quad "
    r"J_{WO}^{i}: \omega_{WO} = \omega_{WT_i},\ v_{WO} = v_{WT_i} + \omega_{WT_i} \times p_{T_iO}$",
    "rigid_reference": r"$\dot{\bar{x}}_{rg} = k_{rg}\ e(X_{WO}^{L}, X_{WO}^{R}),\quad X_{WO}^{i} ="
    r" X_{WT_i} X_{T_iO},"
    r"\quad X_{T_iO} = X_{WT_i}^{-1}(t_g)\,X_{WO}(t_g)$",
    "object_jacobian": r"$J_{o} = J_{WO}^{L} \in \mathbb{R}^{6 \times 14},\quad "
    r"\dot{\bar{x}}_{o} = [\mathrm{sat}_{\omega}(\gamma_o\,\theta k)"
    r" ;\ \mathrm{sat}_v(\gamma_o\,(p_{WG_o} - p_{WO}))]$",
    "stop": r"$J_{stop} = I_{14},\quad \dot{\bar{x}}_{stop} = 0$",
    # mission 3: the cooperation policy
    "coop_noncoop": r"$\dot{x}_i = J_{WO_i}\,\dot{q}_i,\quad H_i = J_{WO_i} K_i,\quad i \in \{a, b\}$",
    "coop_weights": r"$\mu_i = \mu_0 + \|\dot{\bar{x}} - \dot{x}_i\|,\quad "
    r"\hat{\dot{x}} = \frac{\mu_a \dot{x}_a + \mu_b \dot{x}_b}{\mu_a + \mu_b}$",
    "coop_feasible": r"$C = [H_a,\ -H_b],\quad \left[\substack{\tilde{\dot{x}}_a"
    r" \\ \tilde{\dot{x}}_b}\right] = "
    r"\mathrm{blkdiag}(H_a, H_b)\,(I_{12} - C^{\#} C) "
    r"\left[\substack{\hat{\dot{x}} \\ \hat{\dot{x}}}\right]$",
    # mission 1 tasks (command ydot = [qdot (7); omega_V; v_V], 13)
    "uvms_ydot": r"$\dot{y} = [\dot{q}\,(7);\ \omega_V\,(3);\ v_V\,(3)] \in \mathbb{R}^{13}$"
    r" (vehicle twist in V)",
    "vehicle_position": r"$J_{vp} = J_{v,WV}\ (3 \times 13),\quad \dot{\bar{x}}_{vp} = "
    r"\mathrm{sat}(\gamma\,(p_{WG} - p_{WV})) - c$; position_hold: its x, y rows"
    r" ($c$: the estimated current, world)",
    "vehicle_heading": r"$J_{\psi} = a^T J_{\omega,WV},\quad \dot{\bar{x}}_{\psi} = \mathrm{sat}(\gamma\,"
    r"\mathrm{wrap}(\psi_g - \psi))$",
    "vehicle_attitude": r"$\dot{\phi} = \frac{\cos\psi\,\omega_x + \sin\psi\,\omega_y}{\cos\theta_p},\ "
    r"\dot{\theta}_p = -\sin\psi\,\omega_x + \cos\psi\,\omega_y,\quad \dot{\bar{x}} = \mathrm{sat}(\gamma\,"
    r"[\phi_g - \phi;\ \theta_{p,g} - \theta_p])$ ($\omega$ in W)",
    "uvms_ma": r"$J_{ma} = e_z^T\,J_{v,WV},\quad a_{ma} = B^{\downarrow}(h; h_{\min}, h_{\min} + \delta_h),"
    r"\quad \dot{\bar{x}}_{ma} = \mathrm{sat}(\gamma_{ma}\,(h_{\min} + \delta_h - h))$ (h from the"
    r" altimeter)",
    "ha_task": r"$\phi = \angle(z_V, z_W),\quad J_{ha} = -n^T J_{\omega,WV},\ n = \frac{z_V \times z_W}"
    r"{\|z_V \times z_W\|},\quad a_{ha} = B^{\uparrow}(\phi; \phi_{\max} - \delta_\phi, \phi_{\max})$",
    "ha_reference": r"$\dot{\bar{x}}_{ha} = \mathrm{sat}(\gamma_{ha}\,(\phi_{\max} - \delta_\phi -"
    r" \beta - \phi))$",
    "align_angle": r"$\theta = \mathrm{atan2}(d_y, d_x) - \psi,\quad d = p_{WN} - p_{WV},\quad "
    r"\psi$ = heading of the horizontal projection of $x_V$",
    "align_jacobian": r"$J_{\theta} = \frac{[d_y,\ -d_x,\ 0]}{\|d_h\|^2} J_{v,WV} - a^T J_{\omega,WV} "
    r"\in \mathbb{R}^{1 \times 13},\quad \dot{\psi} = a^T \omega_{WV}$",
    "align_reference": r"$\dot{\bar{x}}_{\theta} ="
    r" -\mathrm{sign}(\theta)\,\min\left(\max\left(k_\theta |\theta|,\ "
    r"r_{\min} B^{\uparrow}(|\theta|; 0, \theta_f)\right),\ r_{\max}\right)$",
    "landing_gate": r"$\dot{\bar{x}}_{land} = g\ \mathrm{clip}(\gamma\,(h_c - \hat{h})),\quad g = \prod_i "
    r"B^{\downarrow}(m_i; m_i^{open}, m_i^{closed})$, $m$: |misalignment|, base-nodule distance",
    "hull_clearance": r"$\hat{h} = \min_j \left(z_j - a - b\,x_j - c\,y_j\right),\quad "
    r"J_{land} = [-b,\ -c,\ 1]\,(J_{v,WV} - [p_{Wk^*} - p_{WV}]_\times J_{\omega,WV})$",
    "workspace": r"$d = \|(p_{WN} - p_{WV})_h\| - \ell,\quad J_{ws} = -u^T J_{v,WV},\quad a_{ws} = "
    r"B^{\uparrow}(d; d_{\max} - \delta, d_{\max}),\quad \dot{\bar{x}}_{ws} ="
    r" \mathrm{sat}(\gamma\,(d_{\max} - \delta - \beta - d))$",
    "frozen": r"$J_{frz} = [0_{6 \times 7},\ I_6],\quad \dot{\bar{x}}_{frz} = 0$ (vehicle twist zero)",
    "tool_nodule": r"$J_{tp} = J_{v,WT},\ \dot{\bar{x}}_{tp} = \mathrm{sat}(\gamma\,(p_{WG} - p_{WT})),\quad "
    r"J_{td} = [e_x, e_y]^T_{T} J_{\omega,WT}$ (tool z to $-z_W$, spin free)",
}
"""Every formula of the report by key (mathtext: no \\begin{cases}, no bmatrix)."""


CACHE_DIR = Path(__file__).resolve().parent / "static" / "formulas"
"""Rendered formulas, one SVG per formula text (mathtext's parser costs about 0.3 s a formula, most of
a build's time): named by a hash of the text, the font size, matplotlib's version and the rewrite's
(``svgslim.VERSION``), so a changed formula, another matplotlib or another rewrite renders anew."""
FORMULAS_DIR = "formulas"
"""The folder of the report (beside ``report.html``) holding the formulas' SVG files."""


def _cache_path(key: str, fontsize: float) -> Path:
    text = f"{FORMULAS[key]}|{fontsize}|{mpl.__version__}|slim {svgslim.VERSION}"
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    return CACHE_DIR / f"{key}-{digest}.svg"


def formula_img(key: str) -> str:
    """The ``<img>`` of formula ``key`` in the report (its file: ``FORMULAS_DIR/<key>.svg``); its text
    is the mathtext source."""
    from html import escape

    return f'<img src="{FORMULAS_DIR}/{key}.svg" alt="{escape(FORMULAS[key])}">'


@functools.cache
def formula_svg(key: str, fontsize: float = 11.0) -> str:
    """The formula ``key`` as an ``<svg>`` document: from ``CACHE_DIR`` when rendered before, else
    rendered and stored there (a read-only checkout renders every build)."""
    path = _cache_path(key, fontsize)
    if path.is_file():
        return path.read_text()
    text = render_formula(key, fontsize)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError:
        pass
    return text


def render_formula(key: str, fontsize: float = 11.0) -> str:
    """The formula ``key`` rendered by matplotlib's mathtext as an ``<svg>`` document (one filled path
    per glyph: ``svgslim.slim`` of mathtext's glyph ``<use>`` elements)."""
    tex = FORMULAS[key]
    buf = io.StringIO()
    with mpl.rc_context({"svg.hashsalt": f"formula-{key}", "svg.fonttype": "path", "mathtext.fontset": "cm"}):
        mathtext.math_to_image(tex, buf, prop=mpl.font_manager.FontProperties(size=fontsize), format="svg")
    text = _METADATA.sub("", _PROLOGUE.sub("", buf.getvalue(), count=1))
    return svgslim.slim(text)
