# Paper 002's user study (Onfiani et al., second validation phase): six conditions of the
# χ × δ grid of its Fig. 8, one fixed order, and after each condition four NASA-TLX subscales
# on a 6-point scale (its Fig. 14).
#
# The paper states the rule, not the list: "starting from χ = 100 N/m, δ = 0.01 m, first the
# stiffness χ is increased and then the radius δ of the tube is augmented", six conditions.
# One walk that follows the rule and gives six is χ = 100 → 500 → 2500 N/m at δ = 0.01 m,
# then the same χ steps at the enlarged channel δ = 0.03 m (its claims compare δ at several
# χ: "especially with higher χ values"). This reading is ours; edit the list if you know the
# paper's. Nor does it state the laps per condition: 3 here.
study: paper002
title: "Paper 002 user study: six (χ, δ) conditions, four NASA-TLX subscales on a 6-point scale"
description: >
  Guiding virtual fixture on the demonstrated figure-eight, proxy m = 5 kg, b = 15 N·s/m,
  no assist force; the conditions in the order the paper describes.
exercise: figure-eight
controller: {mass: 5.0, damping: 15.0, f_assist: 0.0}
repetitions: 3
conditions:
  - {id: C1, label: "χ = 100 N/m, δ = 0.01 m", params: {chi: 100, delta: 0.01}}
  - {id: C2, label: "χ = 500 N/m, δ = 0.01 m", params: {chi: 500, delta: 0.01}}
  - {id: C3, label: "χ = 2500 N/m, δ = 0.01 m", params: {chi: 2500, delta: 0.01}}
  - {id: C4, label: "χ = 100 N/m, δ = 0.03 m", params: {chi: 100, delta: 0.03}}
  - {id: C5, label: "χ = 500 N/m, δ = 0.03 m", params: {chi: 500, delta: 0.03}}
  - {id: C6, label: "χ = 2500 N/m, δ = 0.03 m", params: {chi: 2500, delta: 0.03}}
order: {design: fixed}
questionnaire: paper002
