# A study of VCAC's constraint strength γ (paper 000) on the ellipse exercise: four
# conditions, counterbalanced by a Williams design (4 orders), the raw NASA-TLX after each.
study: vcac-gamma
title: "VCAC constraint strength γ ∈ {0, 0.3, 0.7, 1} on the ellipse, raw NASA-TLX"
exercise: ellipse
repetitions: 2
conditions:
  - {id: G0, label: "γ = 0", params: {gamma: 0.0}}
  - {id: G03, label: "γ = 0.3", params: {gamma: 0.3}}
  - {id: G07, label: "γ = 0.7", params: {gamma: 0.7}}
  - {id: G1, label: "γ = 1", params: {gamma: 1.0}}
order: {design: latin}
questionnaire: nasa-tlx
