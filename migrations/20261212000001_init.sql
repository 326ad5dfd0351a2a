-- The study application's data: studies, participants, the robots' plans and every interaction.
-- Landed migrations are never edited: add a new file instead.

create table study (
    id integer primary key,
    slug text not null unique,
    game text not null check (game in ('tag', 'blocks')),
    interactions_per_method integer not null check (interactions_per_method > 0),
    practice_interactions integer not null check (practice_interactions >= 0),
    consent_text text not null,
    completion_url text,
    open integer not null default 1,
    created_ms integer not null
);

create table participant (
    id integer primary key,
    study_id integer not null references study (id),
    -- opaque public id used in URLs
    code text not null unique,
    -- sha256 of the bearer token, hex
    token_hash text not null,
    -- what brings a participant back: 'prolific:PID' or 'label:NAME'
    external_key text,
    prolific_pid text,
    prolific_study_id text,
    prolific_session_id text,
    label text,
    is_bot integer not null default 0,
    -- order of the two robots, assigned when block 1 starts
    arm text check (arm in ('AB', 'BA')),
    phase text not null check (
        phase in ('consent', 'instructions', 'practice', 'block1', 'break', 'block2', 'done', 'declined')
    ),
    completion_code text,
    excluded integer not null default 0,
    created_ms integer not null,
    last_seen_ms integer not null,
    finished_ms integer,
    unique (study_id, external_key)
);

create index participant_study on participant (study_id, phase);

-- The robot's plan for one interaction, stored before the participant's choice is accepted.
create table plan (
    participant_id integer not null references participant (id),
    -- 0 = practice, 1 and 2 = the two blocks
    block integer not null check (block in (0, 1, 2)),
    -- 1-based within the block
    idx integer not null check (idx >= 1),
    method text not null check (method in ('rili', 'lili', 'scripted')),
    -- JSON: the 11 states from home, the 10 actions, the latent
    states text not null,
    actions text not null,
    latent text not null,
    -- the agent's update count when it planned
    updates integer not null,
    -- sha256 of the states JSON, shown before the choice as a commitment
    digest text not null,
    created_ms integer not null,
    primary key (participant_id, block, idx)
);

create table interaction (
    id integer primary key,
    participant_id integer not null references participant (id),
    study_id integer not null references study (id),
    block integer not null check (block in (0, 1, 2)),
    idx integer not null,
    method text not null,
    practice integer not null,
    is_bot integer not null,
    -- θ in radians (tag) or the block index 0-4 (blocks)
    choice real not null,
    -- JSON: the 10 step rewards, and their total
    rewards text not null,
    reward real not null,
    distance real,
    caught integer,
    upper_half integer,
    robot_block integer,
    human_block integer,
    matched integer,
    updates_at_plan integer not null,
    received_ms integer not null,
    -- what the browser reported: ms from showing the interaction to the choice
    client_ms integer,
    unique (participant_id, block, idx),
    foreign key (participant_id, block, idx) references plan (participant_id, block, idx)
);

create index interaction_study on interaction (study_id, method, id);
