-- Each study's robots learn with one named set of hyper-parameters (docs/fast.md); the studies
-- made before presets existed used the paper's.
alter table study add column preset text not null default 'paper' check (preset in ('paper', 'fast'));
