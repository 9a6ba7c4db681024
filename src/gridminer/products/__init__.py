"""ERCOT ancillary-service products for a Load Resource, and the exact multi-product hourly offer.

Generalises Section "Mining Facilities Profit Formulation" of El Helou, Menati & Xie (2023)
from Reg-Up/Reg-Down to every product a mining Load Resource can sell in ERCOT (REGUP, REGDN,
RRS, ECRS, NSPIN) and from one facility to a fleet of machine classes.

Catalogue (data, with units)
----------------------------
:data:`CATALOGUE` / :func:`catalogue` hold, per product, its direction (``up`` = the Load
Resource *reduces* consumption when deployed, ``down`` = it *increases* it), its launch in the
day-ahead market, the delivery requirement a site must meet and its ERCOT source, and the default
deployment rate with its source. :func:`deliverability` applies the requirements to a site's
response capability; :func:`availability` masks products by date; :func:`deployment_rates`
expands flat values, hour-of-day profiles (Central time) or arrays to hours × products.

Worths (the paper's Eqs. w_up, w_dn per product p and machine class k)
----------------------------------------------------------------------
With π_p the capacity price [$/MW], ρ_k the class's mining return [$/MWh] and ε_p the
deployment rate (deployed energy / (capacity × 1 h); ε ≤ 0 for up, ≥ 0 for down products)::

    up:    w_kp = π_p + ρ_k (ε_p + 1{ρ_k < 0})
    down:  w_kp = π_p + ρ_k (ε_p − 1{ρ_k ≥ 0})

Why. A class with capacity C_k offering c_kp MW of each product must, to be able to deliver
every award at once, keep running at least the up-awards (it can only stop what runs) and keep
idle at least the down-awards (it can only start what is idle)::

    Σ_{p up} c_kp  ≤  consumption x_k  ≤  C_k − Σ_{p down} c_kp     ⇒     Σ_p c_kp ≤ C_k .

Given the awards, the cheapest admissible consumption is the paper's baseline rule: ρ_k ≥ 0 ⇒
mine as much as allowed, x_k = C_k − Σ_down c; ρ_k < 0 ⇒ run only what the up-awards need,
x_k = Σ_up c. Deployment moves consumption by ε_p c_kp per product. The hour's net reward is
therefore::

    R_k = Σ_p π_p c_kp + ρ_k x_k + ρ_k Σ_p ε_p c_kp
        = Σ_p w_kp c_kp + C_k max(ρ_k, 0)

(ρ ≥ 0: ρ(C − Σ_down c) = C ρ − Σ_down ρ c; ρ < 0: ρ Σ_up c = Σ_up ρ·1{ρ<0} c), which for one
class and REGUP+REGDN is the paper's Eq. net_rewards. Each class keeps its own ρ_k, so a site
is a merit order: the least profitable class has the largest worth for every product and is
curtailed first, and the site's offer cost is a step curve (:func:`offer_curve`).

The hourly optimum
------------------
``maximise Σ_k Σ_p w_kp c_kp`` s.t. ``Σ_p c_kp ≤ C_k`` (each class), ``Σ_k c_kp ≤ Q_p`` (each
product: deliverable MW, a user limit, 0 when unavailable, +inf when none), ``c ≥ 0``
(:func:`optimal_allocation`, :func:`optimal_allocation_from_prices`). Without binding caps it
is separable: each class puts all of C_k on its best positive-worth product, which attains the
upper bound Σ_k C_k max(0, max_p w_kp). With binding caps it is a small transportation problem,
solved exactly by shortest augmenting paths from the separable allocation (:mod:`gridminer.products._kernels`;
proof sketch there; :func:`gridminer.reference.products_lp` solves the same LP with HiGHS and
the tests compare both under hypothesis). Greedy by worth is not exact once caps bind.

Ties: products in their given order (REGUP before REGDN: the paper's rule), classes in merit
order (least profitable first). NaN worths (no price, product not yet launched) never win.
With REGUP and REGDN only, one class and no caps the result equals
:func:`gridminer.participation.decide` bit for bit.
"""

from gridminer.products import allocation as _allocation
from gridminer.products import catalogue as _catalogue
from gridminer.products.allocation import Allocation as Allocation
from gridminer.products.allocation import Settlement as Settlement
from gridminer.products.allocation import best_product as best_product
from gridminer.products.allocation import decide_and_settle as decide_and_settle
from gridminer.products.allocation import net_reward_usd as net_reward_usd
from gridminer.products.allocation import offer_curve as offer_curve
from gridminer.products.allocation import optimal_allocation as optimal_allocation
from gridminer.products.allocation import optimal_allocation_from_prices as optimal_allocation_from_prices
from gridminer.products.allocation import worths as worths
from gridminer.products.catalogue import CATALOGUE as CATALOGUE
from gridminer.products.catalogue import PRODUCT_CODES as PRODUCT_CODES
from gridminer.products.catalogue import Deliverability as Deliverability
from gridminer.products.catalogue import Product as Product
from gridminer.products.catalogue import availability as availability
from gridminer.products.catalogue import catalogue as catalogue
from gridminer.products.catalogue import deliverability as deliverability
from gridminer.products.catalogue import deployment_rates as deployment_rates
from gridminer.products.catalogue import directions as directions
from gridminer.products.catalogue import get_product as get_product

__all__ = [*_catalogue.__all__, *_allocation.__all__]
